// The page: model once, weights and audio over the WebSocket, the face drawn for the
// media time being heard on the browser's audio clock (docs/web.md).
"use strict";
import {Face, parseModel} from "./face.js";

const params = new URLSearchParams(location.search);
const token = params.get("token");
const fixedSize = params.get("size") ? Number(params.get("size")) : null;  // tests: a fixed canvas
const withToken = (path) => token ? `${path}?token=${encodeURIComponent(token)}` : path;
const $ = (id) => document.getElementById(id);
const PLAYOUT_DELAY = 0.25;  // seconds the page starts out behind the server's clock: room for a busy main thread
const MAX_DELAY = 10.0;  // late audio grows the delay as far as it needs; this only bounds a runaway
const CALM_REPORTS = 5;  // the worklet's slack reports (2 s each) that must all have room to spare ...
const CALM_SLACK = 0.3;  // ... this much (s), before the delay shrinks back ...
const KEPT_SLACK = 0.2;  // ... to leave this much
const EVENT_MARGIN = 0.08;  // a caption should reach the page this long before its word is heard
const FADE_SECONDS = 0.02;

const stats = window.mimika = {
  frames: [],          // per drawn frame: {drawn, heard, at} (media seconds, performance ms)
  drawn: 0, late: 0, bytes: {frames: 0, audio: 0, text: 0}, messages: 0,
  state: "loading", words: [], fades: [], errors: [], audioRunning: false, history: [], emotions: [],
  resyncs: [],         // the playout's changes of delay: {kind: "grow" | "shrink", by, delay, at}
};

class Timeline {
  // Media time on the page: the server's clock estimate minus the playout delay; with audio,
  // the AudioContext's clock (currentTime corrected by the output latency) rules.
  constructor() {
    this.serverMinusPerf = null; this.audio = null; this.rate = 0; this.offset = null;
    this.delay = PLAYOUT_DELAY;  // how far behind the server the page plays (from the next silence)
  }

  observe(serverClock) {  // a message stamped with the server's clock at send: transit only delays it
    const estimate = serverClock - performance.now() / 1000;
    if (this.serverMinusPerf === null || estimate > this.serverMinusPerf) this.serverMinusPerf = estimate;
  }

  serverNow() { return this.serverMinusPerf === null ? null : performance.now() / 1000 + this.serverMinusPerf; }

  contextHeard() {  // context seconds of the sample leaving the speaker now
    const ctx = this.audio.context;
    if (ctx.getOutputTimestamp) {
      const ts = ctx.getOutputTimestamp();
      if (ts.contextTime > 0) return ts.contextTime + (performance.now() - ts.performanceTime) / 1000;
    }
    return ctx.currentTime - (ctx.outputLatency || ctx.baseLatency || 0);
  }

  heard() {  // media seconds being heard now: what the worklet says it plays, once it has said
    if (this.audio && this.offset !== null) {
      const sample = this.audio.sampleAt(this.contextHeard() * this.rate);
      return sample !== null ? sample / this.rate : this.contextHeard() + this.offset / this.rate;
    }
    const now = this.serverNow();
    return now === null ? null : now - this.delay;
  }

  late(time) {
    // an event for media `time` reached the page with less than EVENT_MARGIN to spare (a
    // main thread that ran late: messages wait behind drawing under load): play further
    // behind the server from the next silence on, as a jitter buffer grows
    // against the timeline wanted (not yet in effect while sound plays): a burst of late
    // words grows the delay once, by the latest's lateness
    const now = this.serverNow();
    if (now === null || time - (now - this.delay) >= EVENT_MARGIN) return;
    this.delay = Math.min(MAX_DELAY, this.delay + (EVENT_MARGIN - (time - (now - this.delay))) + 0.05);
    stats.delay = this.delay;
  }

  anchor() {  // where the worklet's frames stand on the media timeline
    if (!this.audio || this.serverMinusPerf === null) return;
    const offset = Math.round((this.serverNow() - this.delay - this.contextHeard()) * this.rate);
    // moving back (a longer delay) waits for silence; moving ahead (shorter) for nothing
    // queued either, so that it skips no sound
    const ahead = this.offset !== null && offset > this.offset;
    const quiet = !this.audio.audible && !(ahead && this.audio.last && this.audio.last.queued);
    if (this.offset === null || (Math.abs(offset - this.offset) > 0.005 * this.rate && quiet)) {
      this.offset = offset;
      this.audio.node.port.postMessage({type: "offset", offset});
    }
  }

  resynced(offset, by) {  // the worklet played late audio by starting it `by` samples later
    this.offset = offset;
    // the worklet now plays this far behind the server: the wanted delay is at least that
    const playing = this.serverNow() - this.contextHeard() - offset / this.rate;
    this.delay = Math.min(MAX_DELAY, Math.max(this.delay, playing));
    this.slacks = [];
    stats.delay = this.delay;
    stats.resyncs.push({kind: "grow", by: by / this.rate, delay: this.delay, at: performance.now()});
  }

  slack(samples) {  // the least time to spare of the chunks of the last 2 s: shrink once calm
    this.slacks = [...(this.slacks || []), samples / this.rate].slice(-CALM_REPORTS);
    const least = Math.min(...this.slacks);
    if (this.slacks.length < CALM_REPORTS || least <= CALM_SLACK || this.delay <= PLAYOUT_DELAY) return;
    const delay = Math.max(PLAYOUT_DELAY, this.delay - (least - KEPT_SLACK));
    stats.resyncs.push({kind: "shrink", by: delay - this.delay, delay, at: performance.now()});
    this.delay = delay;
    this.slacks = [];
    stats.delay = this.delay;
  }
}

class Audio {
  constructor(rate, opus = false) {
    this.rate = rate; this.context = null; this.pending = []; this.audible = false; this.opus = opus;
    this.packets = [];  // Opus packets that came before the sound started
  }

  async start() {
    const context = new AudioContext({sampleRate: this.rate, latencyHint: "interactive"});
    await context.audioWorklet.addModule("worklet.js");
    this.node = new AudioWorkletNode(context, "mimika-player", {outputChannelCount: [1]});
    this.node.connect(context.destination);
    this.node.port.onmessage = (e) => {
      const kind = e.data.kind;
      if (kind === "faded") return this.onFaded && this.onFaded(e.data);
      if (kind === "resync") return timeline.resynced(e.data.offset, e.data.by);
      if (kind === "slack") return timeline.slack(e.data.samples);
      this.audible = e.data.audible;
      this.last = e.data;
    };
    this.context = context;
    if (context.state !== "running") await context.resume();
    for (const m of this.pending) this.node.port.postMessage(m);
    this.pending = [];
    if (this.opus) {  // a worker decodes; its samples go to the worklet without this thread
      if (typeof AudioDecoder === "undefined") throw new Error("this browser has no WebCodecs AudioDecoder for Opus");
      this.decoder = new Worker("decoder.js");
      this.decoder.onmessage = (e) => stats.errors.push({message: `opus: ${e.data.error}`});
      const channel = new MessageChannel();
      this.node.port.postMessage({type: "port", port: channel.port1}, [channel.port1]);
      this.decoder.postMessage({type: "port", port: channel.port2, rate: this.rate}, [channel.port2]);
      for (const p of this.packets) this.decoder.postMessage(p, [p.data.buffer]);
      this.packets = [];
    }
  }

  packet(first, time, data) {
    const message = {type: "packet", first, time, data};
    if (this.decoder) this.decoder.postMessage(message, [data.buffer]);
    else if (this.packets.push(message) > 500) this.packets.splice(0, 250);
  }

  send(message, transfer) {
    if (this.node) this.node.port.postMessage(message, transfer || []); else this.pending.push(message);
  }

  // media sample the worklet reports as going out at context frame `frame` (its latest report)
  sampleAt(frame) { return this.last ? this.last.sample + (frame - this.last.frame) : null; }
}

class Frames {
  // face frames keyed by media time; a frame replaces any stored at or after its time
  constructor() { this.times = []; this.values = []; }
  add(time, values) {
    let n = this.times.length;
    while (n > 0 && this.times[n - 1] >= time) n--;
    this.times.length = n; this.values.length = n;
    this.times.push(time); this.values.push(values);
    if (this.times.length > 600) { this.times.splice(0, 300); this.values.splice(0, 300); }
  }
  dropAfter(time) {
    let n = this.times.length;
    while (n > 1 && this.times[n - 1] > time) n--;
    this.times.length = n; this.values.length = n;
  }
  at(time, out) {  // linear between the frames round `time`; returns the media time shown
    const t = this.times, n = t.length;
    if (!n) return null;
    if (time <= t[0]) { out.set(this.values[0]); return t[0]; }
    if (time >= t[n - 1]) { out.set(this.values[n - 1]); return t[n - 1]; }
    let lo = 0, hi = n - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (t[mid] <= time) lo = mid; else hi = mid; }
    const f = (time - t[lo]) / (t[hi] - t[lo]), a = this.values[lo], b = this.values[hi];
    for (let i = 0; i < out.length; i++) out[i] = a[i] + (b[i] - a[i]) * f;
    return time;
  }
}

const timeline = new Timeline();
const frames = new Frames();
let face = null, audio = null, socket = null, retry = 0, captions = [], utterances = [];
let still = null;  // a pose held instead of the live frames (mimikaPose: comparisons, tests)

function setState(state, text) {
  stats.state = state;
  const el = $("state");
  el.dataset.state = state;
  el.textContent = text || state;
}

async function load() {
  const [modelResponse, shaderResponse] = await Promise.all([fetch(withToken("model.bin")), fetch(withToken("shaders.json"))]);
  if (!modelResponse.ok || !shaderResponse.ok) throw new Error(`model: HTTP ${modelResponse.status}`);
  const model = parseModel(await modelResponse.arrayBuffer());
  const canvas = $("face");
  const gl = canvas.getContext("webgl2", {antialias: false, alpha: false, preserveDrawingBuffer: true});
  if (!gl) throw new Error("this browser has no WebGL2");
  face = new Face(gl, model, await shaderResponse.json());
  await face.ready;
  stats.missingUniforms = face.missingUniforms();
  window.mimikaFace = face;  // for measuring from the console
  stats.slots = model.frame;
  stats.modelBytes = model.byteLength;
  face.pose(new Float32Array(model.frame.length));
  requestAnimationFrame(draw);
}

function resize() {
  const canvas = $("face");
  const ratio = fixedSize ? 1 : window.devicePixelRatio || 1;
  const box = canvas.parentElement.getBoundingClientRect();
  const w = fixedSize || Math.max(16, Math.floor(box.width)), h = fixedSize || Math.max(16, Math.floor(box.height));
  canvas.style.width = `${w}px`; canvas.style.height = `${h}px`;
  const pw = Math.round(w * ratio), ph = Math.round(h * ratio);
  if (canvas.width !== pw || canvas.height !== ph) { canvas.width = pw; canvas.height = ph; }
}

let compensation = 0;  // seconds from reading the clock to the frame being drawn (measured)

function draw() {
  requestAnimationFrame(draw);
  const began = performance.now();
  resize();
  const heard = timeline.heard();
  let shown = null;
  if (still) {
    face.pose(still);
  } else if (heard !== null && frames.times.length) {
    shown = frames.at(heard + compensation, face.values);
    face.pose(face.values);
  }
  const posed = performance.now();
  const canvas = $("face");
  face.draw(canvas.width, canvas.height);
  face.gl.flush();
  const ease = stats.drawn < 10 ? 0.3 : 0.05;  // milliseconds of this thread per frame
  stats.poseMs = (stats.poseMs || 0) + (posed - began - (stats.poseMs || 0)) * ease;
  stats.drawMs = (stats.drawMs || 0) + (performance.now() - posed - (stats.drawMs || 0)) * ease;
  stats.drawn++;
  // what is heard once the frame is drawn, from what the worklet says it played: the frame
  // was posed for `shown`, so their difference is how far the face is from the sound
  const after = timeline.heard();
  if (heard !== null && after !== null) {
    compensation += (Math.min(Math.max(after - heard, 0), 0.1) - compensation) * (stats.drawn < 10 ? 0.3 : 0.05);
  }
  if (shown !== null && after !== null && audio && audio.last) {
    if (shown < after - 0.0005 && shown === frames.times[frames.times.length - 1]) stats.late++;
    if (stats.frames.length < 20000) stats.frames.push({drawn: shown, heard: after, at: performance.now(), audible: audio.audible, before: heard, last: frames.times[frames.times.length - 1], server: timeline.serverNow(), comp: compensation});
  }
  stats.compensation = compensation;
  showCaption(heard);
}

function showCaption(heard) {
  if (heard === null) return;
  while (utterances.length && heard >= utterances[0].time) {
    const id = utterances.shift().id;
    captions = captions.filter((c) => c.id === id || (c.el.remove(), false));
  }
  for (const c of captions) {
    const now = heard >= c.time && heard < c.end;
    c.el.classList.toggle("now", now);
    if (now && c.record.shownAt === undefined) c.record.shownAt = heard;  // first highlighted
  }
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  socket = new WebSocket(`${scheme}://${location.host}/${token ? "?token=" + encodeURIComponent(token) : ""}`);
  socket.binaryType = "arraybuffer";
  setState("connecting", "connecting…");
  socket.onopen = () => { retry = 0; };
  socket.onmessage = (event) => receive(event.data);
  socket.onclose = () => {
    setState("disconnected", "disconnected: reconnecting…");
    setTimeout(connect, Math.min(5000, 250 * 2 ** retry++));
  };
}

function receive(data) {
  stats.messages++;
  if (typeof data !== "string") return receiveBinary(data);
  stats.bytes.text += data.length;
  const m = JSON.parse(data);
  if (typeof m.clock === "number") timeline.observe(m.clock);
  if (m.type === "ready") {
    // a new connection (perhaps to a restarted server, whose clock starts again): measure
    // its clock afresh, and keep no frames of the last one
    timeline.serverMinusPerf = null;
    timeline.observe(m.clock);
    frames.times.length = 0; frames.values.length = 0;
    if (audio) audio.send({type: "clear"});
    if (timeline.audio) { timeline.offset = null; timeline.anchor(); }
    socket.send(JSON.stringify({type: "watch"}));
    setState("connected", audio && audio.context ? "connected" : "connected: click to hear the face");
    $("chat-box").hidden = !m.responder;
  } else if (m.type === "started") {
    timeline.late(m.time);
    utterances.push({id: m.id, time: m.time});  // its caption replaces the last when it is heard
  } else if (m.type === "word") {
    timeline.late(m.time);
    addWord(m);
  } else if (m.type === "fade") {
    fade(m);
  } else if (m.type === "emotion") {
    $("emotion").value = m.name;
    stats.emotions.push({name: m.name, intensity: m.intensity});
  } else if (m.type === "error") {
    stats.errors.push(m);
    $("log").textContent = `error: ${m.message}`;
  } else if (m.type === "queued") {  // a sentence of the face's answer to a chat, as it is queued
    // its emotion markers are shown on the face, not in the words
    const words = (m.text || "").replace(/\[[^\]]*\]/g, "").replace(/\s+/g, " ").trim();
    if (words && typeof m.ref === "string" && m.ref.startsWith("chat-")) remember("face", words, m.ref);
    else if (m.text) $("log").textContent = m.text;
  }
}

const HISTORY = 50;  // chat lines kept on the page

let chats = 0;

function remember(who, text, ref) {  // the chat so far: what you sent and what the face answered
  const history = $("history");
  const last = history.lastElementChild;
  if (ref && last && last.dataset.ref === ref) {  // the next sentence of the same answer
    last.textContent += " " + text;
    stats.history[stats.history.length - 1].text = last.textContent;
    return;
  }
  const line = document.createElement("li");
  line.className = who;
  line.textContent = text;
  if (ref) line.dataset.ref = ref;
  history.hidden = false;
  history.appendChild(line);
  while (history.children.length > HISTORY) history.firstChild.remove();
  history.scrollTop = history.scrollHeight;
  stats.history.push({who, text});
}

function addWord(m) {
  // words come when their sound is heard at the server; the page hears it timeline.delay later
  const el = document.createElement("span");
  el.textContent = m.text + " ";
  $("caption").appendChild(el);
  const record = {text: m.text, time: m.time, end: m.end, heard: timeline.heard(), clock: m.clock, at: performance.now()};
  captions.push({el, time: m.time, end: m.end, record, id: m.id});
  stats.words.push(record);
}

function fade(m) {
  // an interrupt: the server faded what it plays; the page fades what it plays now
  const heard = timeline.heard();
  const record = {received: performance.now(), heard, from: m.time, end: m.end};
  stats.fades.push(record);
  if (audio && audio.context) {
    record.contextHeard = timeline.contextHeard();
    record.contextNow = audio.context.currentTime;
    record.outputLatency = record.contextNow - record.contextHeard;
    audio.onFaded = (done) => {
      // seconds from the fade message reaching the page to the end of the fade: in the page's
      // output (what the page controls), and heard (plus the device's output latency)
      record.silentAfter = done.end / audio.rate - record.contextNow;
      record.startsAfter = done.from / audio.rate - record.contextNow;
      record.heardSilentAfter = done.end / audio.rate - record.contextHeard;
    };
    audio.send({type: "fade", length: Math.ceil(FADE_SECONDS * audio.rate)});
  }
  if (heard !== null) frames.dropAfter(heard);
}

function half(h) {  // IEEE 754 binary16 -> number
  const sign = h & 0x8000 ? -1 : 1, exponent = (h >> 10) & 0x1f, fraction = h & 0x3ff;
  if (exponent === 0) return sign * fraction * 2 ** -24;
  if (exponent === 31) return fraction ? NaN : sign * Infinity;
  return sign * (1 + fraction / 1024) * 2 ** (exponent - 15);
}

function receiveBinary(buffer) {
  const view = new DataView(buffer), kind = view.getUint8(0);
  if (kind === 1) {
    stats.bytes.frames += buffer.byteLength;
    const count = view.getUint32(4, true), time = view.getFloat64(8, true), clock = view.getFloat64(16, true);
    timeline.observe(clock);
    // a bit per value (set: not zero), then the set values as float16 (frames.py)
    const values = new Float32Array(count), bits = new Uint8Array(buffer, 24, (count + 7) >> 3);
    let at = 24 + bits.length;
    for (let i = 0; i < count; i++) {
      if (bits[i >> 3] >> (i & 7) & 1) { values[i] = half(view.getUint16(at, true)); at += 2; }
    }
    frames.add(time, values);
    timeline.anchor();
  } else if (kind === 3) {  // an Opus packet (plugins/web/opus.py)
    stats.bytes.audio += buffer.byteLength;
    const first = view.getUint8(1) === 1, rate = view.getUint32(4, true), time = view.getFloat64(8, true);
    if (!audio) {
      audio = new Audio(rate, true);
      timeline.rate = rate;
      if (stats.autoplay) startAudio();
    }
    audio.packet(first, time, new Uint8Array(buffer.slice(16)));
  } else if (kind === 2) {
    stats.bytes.audio += buffer.byteLength;
    const rate = view.getUint32(4, true), start = view.getFloat64(8, true);
    const pcm = new Int16Array(buffer.slice(16));
    const samples = new Float32Array(pcm.length);
    for (let i = 0; i < pcm.length; i++) samples[i] = pcm[i] / 32767;
    if (!audio) {
      audio = new Audio(rate);
      timeline.rate = rate;
      if (stats.autoplay) startAudio();
    }
    audio.send({type: "audio", start, samples}, [samples.buffer]);
  }
}

async function startAudio() {
  if (!audio || audio.context) return;
  try {
    await audio.start();
    timeline.audio = audio;
    stats.audioRunning = audio.context.state === "running";
    timeline.anchor();
    $("start").hidden = true;
    if (stats.state === "connected") setState("connected", "connected");
  } catch (error) {
    stats.errors.push({message: String(error)});
  }
}

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
}

function setUp() {
  stats.autoplay = params.has("autoplay");
  $("start").onclick = () => { stats.autoplay = true; startAudio(); };
  $("say-form").onsubmit = (e) => { e.preventDefault(); startAudio(); send({type: "say", text: $("say-text").value}); };
  $("chat-form").onsubmit = (e) => {
    e.preventDefault(); startAudio();
    const text = $("chat-text").value.trim();
    if (!text) return;
    const ref = `chat-${++chats}`;
    send({type: "chat", text, ref}); remember("you", text); $("chat-text").value = "";
  };
  $("interrupt").onclick = () => send({type: "interrupt"});
  const setEmotion = () => send({type: "emotion", name: $("emotion").value, intensity: Number($("intensity").value) / 100});
  $("emotion").onchange = setEmotion;
  $("intensity").onchange = setEmotion;  // the slider alone sets the emotion shown at its new strength
  window.mimikaSend = send;
  window.mimikaAudioContext = () => audio && audio.context;
  window.mimikaAudioLast = () => audio && audio.last;  // the worklet's latest report (tests)
  window.mimikaPose = (values) => { still = values ? Float32Array.from(values) : null; stats.drawnStill = stats.drawn; };
  load().then(connect).catch((error) => {
    stats.errors.push({message: String(error)});
    setState("failed", `cannot draw the face: ${error.message}`);
  });
}

setUp();
