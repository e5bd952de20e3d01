// Mimika's face as a module a web page embeds (docs/web.md, "Embedding"): the model once,
// weights and audio over the WebSocket, the face drawn for the media time being heard on
// the browser's audio clock. The page `mimika serve --web` serves is built on it (app.js).
//
//   import {MimikaFace} from "http://127.0.0.1:8765/mimika-face.js";
//   const face = await MimikaFace.attach(canvas, {server: "http://127.0.0.1:8765"});
//   face.addEventListener("word", (e) => console.log(e.detail.text));
//   button.onclick = () => { face.startAudio(); face.say("Hello! [joy] Nice to see you."); };
"use strict";

const PLAYOUT_DELAY = 0.25;  // seconds the page starts out behind the server's clock: room for a busy main thread
const MAX_DELAY = 10.0;  // late audio grows the delay as far as it needs; this only bounds a runaway
const CALM_REPORTS = 5;  // the worklet's slack reports (2 s each) that must all have room to spare ...
const CALM_SLACK = 0.3;  // ... this much (s), before the delay shrinks back ...
const KEPT_SLACK = 0.2;  // ... to leave this much
const EVENT_MARGIN = 0.08;  // a caption should reach the page this long before its word is heard
const FADE_SECONDS = 0.02;

class Timeline {
  // Media time on the page: the server's clock estimate minus the playout delay; with audio,
  // the AudioContext's clock (currentTime corrected by the output latency) rules.
  constructor(stats) {
    this.stats = stats;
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
    this.stats.delay = this.delay;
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
    this.stats.delay = this.delay;
    this.stats.resyncs.push({kind: "grow", by: by / this.rate, delay: this.delay, at: performance.now()});
  }

  slack(samples) {  // the least time to spare of the chunks of the last 2 s: shrink once calm
    this.slacks = [...(this.slacks || []), samples / this.rate].slice(-CALM_REPORTS);
    const least = Math.min(...this.slacks);
    if (this.slacks.length < CALM_REPORTS || least <= CALM_SLACK || this.delay <= PLAYOUT_DELAY) return;
    const delay = Math.max(PLAYOUT_DELAY, this.delay - (least - KEPT_SLACK));
    this.stats.resyncs.push({kind: "shrink", by: delay - this.delay, delay, at: performance.now()});
    this.delay = delay;
    this.slacks = [];
    this.stats.delay = this.delay;
  }
}

class Audio {
  constructor(rate, opus, timeline, stats, url) {
    this.timeline = timeline; this.stats = stats; this.url = url;  // url(name): a file of the server's
    this.rate = rate; this.context = null; this.pending = []; this.audible = false; this.opus = opus;
    this.packets = [];  // Opus packets that came before the sound started
  }

  async start() {
    const context = new AudioContext({sampleRate: this.rate, latencyHint: "interactive"});
    await context.audioWorklet.addModule(this.url("worklet.js"));
    this.node = new AudioWorkletNode(context, "mimika-player", {outputChannelCount: [1]});
    this.node.connect(context.destination);
    this.node.port.onmessage = (e) => {
      const kind = e.data.kind;
      if (kind === "faded") {
        if (e.data.idle && this.onSilent) this.onSilent(e.data);  // silent from the fade on
        return this.onFaded && this.onFaded(e.data);
      }
      if (kind === "resync") return this.timeline.resynced(e.data.offset, e.data.by);
      if (kind === "slack") return this.timeline.slack(e.data.samples);
      if (this.audible && !e.data.audible && this.onSilent) this.onSilent(e.data);  // sound to silence
      this.audible = e.data.audible;
      this.last = e.data;
      this.stats.peak = Math.max(this.stats.peak, e.data.peak);
    };
    this.context = context;
    if (context.state !== "running") await context.resume();
    for (const m of this.pending) this.node.port.postMessage(m);
    this.pending = [];
    if (this.opus) {  // a worker decodes; its samples go to the worklet without this thread
      if (typeof AudioDecoder === "undefined") throw new Error("this browser has no WebCodecs AudioDecoder for Opus");
      // a worker must come from the page's own origin: on an embedding page (another one)
      // the decoder's source is fetched (CORS) and started from a blob URL, which that
      // page's policy must allow (worker-src blob:); the server's own page needs neither
      const url = this.url("decoder.js");
      const own = new URL(url).origin === location.origin;
      this.decoder = new Worker(own ? url : URL.createObjectURL(await (await fetch(url)).blob()));
      this.decoder.onmessage = (e) => this.stats.errors.push({message: `opus: ${e.data.error}`});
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

function half(h) {  // IEEE 754 binary16 -> number
  const sign = h & 0x8000 ? -1 : 1, exponent = (h >> 10) & 0x1f, fraction = h & 0x3ff;
  if (exponent === 0) return sign * fraction * 2 ** -24;
  if (exponent === 31) return fraction ? NaN : sign * Infinity;
  return sign * (1 + fraction / 1024) * 2 ** (exponent - 15);
}

function newStats() {
  return {
    frames: [],          // per drawn frame: {drawn, heard, at} (media seconds, performance ms)
    drawn: 0, late: 0, bytes: {frames: 0, audio: 0, text: 0}, messages: 0,
    state: "loading", words: [], fades: [], errors: [], audioRunning: false, history: [], emotions: [],
    peak: 0,             // the loudest sample the worklet played (a test sets it back to 0)
    resyncs: [],         // the playout's changes of delay: {kind: "grow" | "shrink", by, delay, at}
  };
}

export class MimikaFace extends EventTarget {
  // Events (each a CustomEvent, the message in `detail`): every message the server sends
  // by its type (ready, started, word, emotion, finished, queued, replied, error, fade,
  // listening, speech, partial, transcript, barge_in: docs/protocol.md), and the page's own:
  // "state" ({state, text}) and "spoken" (a word, once its sound is heard here).

  static async attach(canvas, options = {}) {
    const face = new MimikaFace(canvas, options);
    await face.load();
    face.connect();
    return face;
  }

  constructor(canvas, {server, token, size, autoplay} = {}) {
    super();
    const base = new URL(server || new URL(".", import.meta.url));
    this.base = base;
    this.token = token ?? new URL(import.meta.url).searchParams.get("token") ?? new URL(location.href).searchParams.get("token");
    this.canvas = canvas;
    this.fixedSize = size || null;  // a fixed canvas size (tests), else the canvas's box
    this.autoplay = Boolean(autoplay);
    this.stats = newStats();
    this.timeline = new Timeline(this.stats);
    this.frames = new Frames();
    this.audio = null; this.socket = null; this.retry = 0; this.closed = false;
    this.still = null;  // a pose held instead of the live frames (pose(): comparisons, tests)
    this.compensation = 0;  // seconds from reading the clock to the frame being drawn (measured)
    this.spoken = [];  // words that came, not yet heard
    this.orbit = {yaw: 0, pitch: 0, zoom: 1};
  }

  url(name) {  // a file of the server's, with the token where one is needed
    const url = new URL(name, this.base);
    if (this.token) url.searchParams.set("token", this.token);
    return url.href;
  }

  emit(type, detail) { this.dispatchEvent(new CustomEvent(type, {detail})); }

  setState(state, text) {
    this.stats.state = state;
    this.emit("state", {state, text: text || state});
  }

  // --- what a page calls ---------------------------------------------------------------

  say(text) { this.startAudio(); return this.send({type: "say", text}); }
  chat(text, ref) { this.startAudio(); return this.send({type: "chat", text, ref}); }
  interrupt() { return this.send({type: "interrupt"}); }
  setEmotion(name, intensity = 1) { return this.send({type: "emotion", name, intensity}); }
  setVoice(name) { return this.send({type: "voice", name}); }  // one of `ready`'s voices
  listen(on = true) { return this.send({type: "listen", on}); }  // the server's microphone

  async microphone(on = true) {
    // this page's microphone for the server's listener: 16 kHz int16 over the WebSocket
    // (binary kind 4, after the page's playout delay as float32: page_mic.py)
    if (!on) {
      const mic = this.mic;
      this.mic = null;
      if (mic) { mic.stream.getTracks().forEach((t) => t.stop()); mic.context.close(); }
      return this.send({type: "listen", on: false});
    }
    if (this.mic) return true;
    const stream = await navigator.mediaDevices.getUserMedia({audio: {echoCancellation: true, noiseSuppression: true, channelCount: 1}});
    // the server listens before the first piece comes (a piece before it would be refused)
    if (!this.send({type: "listen", on: true, source: "page"})) throw new Error("not connected to the server");
    const context = new AudioContext();
    await context.audioWorklet.addModule(this.url("worklet.js"));
    const node = new AudioWorkletNode(context, "mimika-mic", {numberOfOutputs: 0});
    context.createMediaStreamSource(stream).connect(node);
    node.port.onmessage = (e) => {
      const socket = this.socket;
      if (!socket || socket.readyState !== WebSocket.OPEN) return;
      const frame = new ArrayBuffer(8 + e.data.byteLength), view = new DataView(frame);
      view.setUint8(0, 4);
      view.setFloat32(4, this.playoutDelay(), true);
      new Uint8Array(frame, 8).set(new Uint8Array(e.data));
      socket.send(frame);
      this.stats.micBytes = (this.stats.micBytes || 0) + frame.byteLength;
    };
    if (context.state !== "running") await context.resume();
    this.mic = {stream, context, node};
    return true;
  }

  playoutDelay() {  // how far behind the server what this page plays is heard (s)
    const now = this.timeline.serverNow(), heard = this.timeline.heard();
    return now !== null && heard !== null ? Math.max(0, Math.min(10, now - heard)) : this.timeline.delay;
  }

  camera({yaw, pitch, zoom, lift} = {}) {
    // orbit about the head (degrees), zoom (2: twice as close) and lift the view's centre
    // (metres, negative: down to the shoulders); {} resets the view
    this.orbit = {yaw: yaw ?? 0, pitch: pitch ?? 0, zoom: zoom ?? 1, lift: lift ?? 0};
    if (this.face && this.face.setOrbit) this.face.setOrbit(this.orbit);
  }

  pose(values) {  // hold a pose (frame numbers) instead of the live frames; null: live again
    this.still = values ? Float32Array.from(values) : null;
    this.stats.drawnStill = this.stats.drawn;
  }

  send(message) {
    const socket = this.socket;
    if (!socket || socket.readyState !== WebSocket.OPEN) return false;
    socket.send(JSON.stringify(message));
    return true;
  }

  async startAudio() {  // needs a user's gesture (a click) before the browser plays sound
    this.autoplay = true;
    const audio = this.audio;
    if (!audio || audio.context) return;
    try {
      await audio.start();
      this.timeline.audio = audio;
      this.stats.audioRunning = audio.context.state === "running";
      this.timeline.anchor();
      this.emit("audio", {running: this.stats.audioRunning});
    } catch (error) {
      this.stats.errors.push({message: String(error)});
    }
  }

  heard() { return this.timeline.heard(); }  // the media time being heard now (s), or null

  close() {
    this.closed = true;
    if (this.mic) this.microphone(false);
    if (this.socket) this.socket.close();
    if (this.audio && this.audio.context) this.audio.context.close();
  }

  // --- the model, the drawing ------------------------------------------------------------

  async load() {
    this.faceModule = await import(this.url("face.js"));
    const [modelResponse, shaderResponse] = await Promise.all([fetch(this.url("model.bin")), fetch(this.url("shaders.json"))]);
    if (!modelResponse.ok || !shaderResponse.ok) {
      const status = modelResponse.ok ? shaderResponse.status : modelResponse.status;
      throw new Error(status === 401 ? "the server needs its token (?token=...)" : `model: HTTP ${status}`);
    }
    const gl = this.canvas.getContext("webgl2", {antialias: false, alpha: false, preserveDrawingBuffer: true});
    if (!gl) throw new Error("this browser has no WebGL2");
    this.shaders = await shaderResponse.json();
    this.face = await this.built(gl, await modelResponse.arrayBuffer());
    this.stats.missingUniforms = this.face.missingUniforms();
    requestAnimationFrame(() => this.draw());
  }

  async built(gl, buffer) {  // a Face of a model binary, its textures decoded, in the current view
    const model = this.faceModule.parseModel(buffer);
    const face = new this.faceModule.Face(gl, model, this.shaders);
    try {
      await face.ready;
    } catch (error) {
      face.dispose();
      throw error;
    }
    face.pose(new Float32Array(model.frame.length));
    if (face.setOrbit) face.setOrbit(this.orbit);
    this.stats.slots = model.frame;
    this.stats.modelBytes = model.byteLength;
    return face;
  }

  setLook(look) {
    // the face in another of `ready`'s looks ({identity, hair}: the choices not named stay as
    // they are); the server builds that model (seconds the first time: a 503 while it does,
    // asked again), this page keeps drawing the last face until the new one is ready. Calls
    // take turns, each on top of the last one asked for; resolves with the look, emits "look"
    const wanted = {...(this.wantedLook || this.look), ...look};
    this.wantedLook = wanted;
    const turn = (this.lookTurn || Promise.resolve()).catch(() => {}).then(() => this.dress(wanted));
    this.lookTurn = turn;
    return turn;
  }

  async dress(wanted) {
    if (this.wantedLook !== wanted) return this.look;  // a later call asks for another: skip this one
    const url = new URL(this.url("model.bin"));
    for (const [name, value] of Object.entries(wanted)) url.searchParams.set(name, value);
    let response;
    for (let attempt = 0; ; attempt++) {
      response = await fetch(url);
      if (response.status !== 503 || attempt >= 20) break;
      const wait = Number(response.headers.get("Retry-After")) || 2;
      await new Promise((done) => setTimeout(done, 1000 * wait));
    }
    if (!response.ok) {
      if (this.wantedLook === wanted) this.wantedLook = null;
      throw new Error(`look: HTTP ${response.status}: ${(await response.text()).trim()}`);
    }
    const face = await this.built(this.face.gl, await response.arrayBuffer());
    if (face.slots.length !== this.face.slots.length) { face.dispose(); throw new Error("look: another model's frames"); }
    const old = this.face;
    this.face = face;
    old.dispose();
    this.look = wanted;
    this.stats.look = wanted;
    this.emit("look", wanted);
    return wanted;
  }

  resize() {
    const canvas = this.canvas;
    const ratio = this.fixedSize ? 1 : window.devicePixelRatio || 1;
    const box = canvas.parentElement.getBoundingClientRect();
    const w = this.fixedSize || Math.max(16, Math.floor(box.width)), h = this.fixedSize || Math.max(16, Math.floor(box.height));
    canvas.style.width = `${w}px`; canvas.style.height = `${h}px`;
    const pw = Math.round(w * ratio), ph = Math.round(h * ratio);
    if (canvas.width !== pw || canvas.height !== ph) { canvas.width = pw; canvas.height = ph; }
  }

  draw() {
    if (this.closed) return;
    requestAnimationFrame(() => this.draw());
    const stats = this.stats, face = this.face, frames = this.frames, timeline = this.timeline;
    const began = performance.now();
    this.resize();
    const heard = timeline.heard();
    let shown = null;
    if (this.still) {
      face.pose(this.still);
    } else if (heard !== null && frames.times.length) {
      shown = frames.at(heard + this.compensation, face.values);
      face.pose(face.values);
    }
    const posed = performance.now();
    face.draw(this.canvas.width, this.canvas.height);
    face.gl.flush();
    const ease = stats.drawn < 10 ? 0.3 : 0.05;  // milliseconds of this thread per frame
    stats.poseMs = (stats.poseMs || 0) + (posed - began - (stats.poseMs || 0)) * ease;
    stats.drawMs = (stats.drawMs || 0) + (performance.now() - posed - (stats.drawMs || 0)) * ease;
    if (stats.drawn++ === 0) stats.firstFrameMs = performance.now();  // from the navigation
    // what is heard once the frame is drawn, from what the worklet says it played: the frame
    // was posed for `shown`, so their difference is how far the face is from the sound
    const after = timeline.heard();
    if (heard !== null && after !== null) {
      this.compensation += (Math.min(Math.max(after - heard, 0), 0.1) - this.compensation) * (stats.drawn < 10 ? 0.3 : 0.05);
    }
    const audio = this.audio;
    if (shown !== null && after !== null && audio && audio.last) {
      if (shown < after - 0.0005 && shown === frames.times[frames.times.length - 1]) stats.late++;
      if (stats.frames.length < 20000) stats.frames.push({drawn: shown, heard: after, at: performance.now(), audible: audio.audible, before: heard, last: frames.times[frames.times.length - 1], server: timeline.serverNow(), comp: this.compensation});
    }
    stats.compensation = this.compensation;
    while (heard !== null && this.spoken.length && heard >= this.spoken[0].time) this.emit("spoken", this.spoken.shift());
    if (this.onframe) this.onframe(heard);
  }

  // --- the connection ----------------------------------------------------------------------

  connect() {
    if (this.closed) return;
    const url = new URL(this.base);
    url.protocol = url.protocol === "https:" ? "wss:" : "ws:";
    url.pathname = "/";
    url.search = this.token ? `?token=${encodeURIComponent(this.token)}` : "";
    const socket = this.socket = new WebSocket(url.href);
    socket.binaryType = "arraybuffer";
    this.setState("connecting", "connecting…");
    socket.onopen = () => { this.retry = 0; };
    socket.onmessage = (event) => this.receive(event.data);
    socket.onclose = () => {
      if (this.closed) return;
      this.setState("disconnected", "disconnected: reconnecting…");
      setTimeout(() => this.connect(), Math.min(5000, 250 * 2 ** this.retry++));
    };
  }

  receive(data) {
    const stats = this.stats, timeline = this.timeline;
    stats.messages++;
    if (typeof data !== "string") return this.receiveBinary(data);
    stats.bytes.text += data.length;
    const m = JSON.parse(data);
    if (typeof m.clock === "number") timeline.observe(m.clock);
    if (m.type === "ready") {
      // a new connection (perhaps to a restarted server, whose clock starts again): measure
      // its clock afresh, and keep no frames of the last one
      timeline.serverMinusPerf = null;
      timeline.observe(m.clock);
      this.frames.times.length = 0; this.frames.values.length = 0;
      if (this.audio) this.audio.send({type: "clear"});
      if (timeline.audio) { timeline.offset = null; timeline.anchor(); }
      this.send({type: "watch"});
      this.responder = Boolean(m.responder);
      // the choices setLook() takes; this page's look where this server offers it (a page
      // that reconnects keeps its face), else the server's own
      this.looks = m.looks || {};
      const kept = Object.entries(this.look || {}).filter(([name, value]) => (this.looks[name] || []).includes(value));
      this.look = {...(m.look || {}), ...Object.fromEntries(kept)};
      this.setState("connected", this.audio && this.audio.context ? "connected" : "connected: click to hear the face");
    } else if (m.type === "started" || m.type === "word") {
      timeline.late(m.time);
      if (m.type === "word") {
        const record = {text: m.text, time: m.time, end: m.end, id: m.id, heard: timeline.heard(), clock: m.clock, at: performance.now()};
        stats.words.push(record);
        this.spoken.push(record);
        m.record = record;
      }
    } else if (m.type === "fade") {
      this.fade(m);
    } else if (m.type === "emotion") {
      stats.emotions.push({name: m.name, intensity: m.intensity});
    } else if (m.type === "error") {
      stats.errors.push(m);
    }
    this.emit(m.type, m);
  }

  fade(m) {
    // an interrupt: the server faded what it plays; the page fades what it plays now
    const timeline = this.timeline, audio = this.audio;
    const heard = timeline.heard();
    const record = {received: performance.now(), heard, from: m.time, end: m.end};
    this.stats.fades.push(record);
    this.spoken = [];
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
      // and measured: the first render quantum (128 frames) the worklet played silent after it
      record.quantum = 128 / audio.rate;
      audio.onSilent = (played) => {
        record.silentAt = played.frame / audio.rate - record.contextNow;
        audio.onSilent = null;
      };
      // silent FADE_SECONDS after the message reached the page, however late the audio
      // thread gets it (worklet.js shortens the ramp by the delay)
      const length = Math.ceil(FADE_SECONDS * audio.rate);
      audio.send({type: "fade", length, until: Math.round(record.contextNow * audio.rate) + length});
      // Opus: the decoder drops what it still holds and fences what it decoded before
      if (audio.decoder) audio.decoder.postMessage({type: "fade"});
    }
    if (heard !== null) this.frames.dropAfter(heard);
  }

  audioFor(rate, opus) {  // the player, made when the first audio comes
    if (!this.audio) {
      this.audio = new Audio(rate, opus, this.timeline, this.stats, (name) => this.url(name));
      this.timeline.rate = rate;
      if (this.autoplay) this.startAudio();
    }
    return this.audio;
  }

  receiveBinary(buffer) {
    const stats = this.stats;
    const view = new DataView(buffer), kind = view.getUint8(0);
    if (kind === 1) {
      stats.bytes.frames += buffer.byteLength;
      const count = view.getUint32(4, true), time = view.getFloat64(8, true), clock = view.getFloat64(16, true);
      this.timeline.observe(clock);
      // a bit per value (set: not zero), then the set values as float16 (frames.py)
      const values = new Float32Array(count), bits = new Uint8Array(buffer, 24, (count + 7) >> 3);
      let at = 24 + bits.length;
      for (let i = 0; i < count; i++) {
        if (bits[i >> 3] >> (i & 7) & 1) { values[i] = half(view.getUint16(at, true)); at += 2; }
      }
      this.frames.add(time, values);
      this.timeline.anchor();
    } else if (kind === 3) {  // an Opus packet (plugins/web/opus.py)
      stats.bytes.audio += buffer.byteLength;
      const first = view.getUint8(1) === 1, rate = view.getUint32(4, true), time = view.getFloat64(8, true);
      this.audioFor(rate, true).packet(first, time, new Uint8Array(buffer.slice(16)));
    } else if (kind === 2) {
      stats.bytes.audio += buffer.byteLength;
      const rate = view.getUint32(4, true), start = view.getFloat64(8, true);
      const pcm = new Int16Array(buffer.slice(16));
      const samples = new Float32Array(pcm.length);
      for (let i = 0; i < pcm.length; i++) samples[i] = pcm[i] / 32767;
      this.audioFor(rate, false).send({type: "audio", start, samples}, [samples.buffer]);
    }
  }
}
