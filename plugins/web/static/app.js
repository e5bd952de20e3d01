// The page `mimika serve --web` serves: the face (mimika-face.js, the module other pages
// embed too) with captions, a say box, the chat, emotion, intensity and the camera.
"use strict";
import {MimikaFace} from "./mimika-face.js";

const params = new URLSearchParams(location.search);
const $ = (id) => document.getElementById(id);
const HISTORY = 50;  // chat lines kept on the page
const VIEWS = {  // the View picker's cameras, from the profile's
  head: {}, face: {zoom: 1.5}, "three-quarter": {yaw: -35}, profile: {yaw: -90}, bust: {zoom: 0.7, lift: -0.08},
};

const face = new MimikaFace($("face"), {
  server: location.href,
  token: params.get("token"),
  size: params.get("size") ? Number(params.get("size")) : null,  // tests: a fixed canvas
  autoplay: params.has("autoplay"),  // tests: stands in for the click a person gives
});
const stats = window.mimika = face.stats;
let captions = [], utterances = [], chats = 0, heardTurn = null;

face.addEventListener("state", ({detail}) => {
  const el = $("state");
  el.dataset.state = detail.state;
  el.textContent = detail.text;
});
face.addEventListener("ready", ({detail}) => {
  $("chat-box").hidden = !detail.responder;
  $("talk").hidden = !(detail.responder && detail.listener);  // the page's microphone: a listener hears it
  const voices = detail.voices || [];
  $("voice").replaceChildren(...voices.map((name) => new Option(name, name, false, name === detail.voice)));
  $("voice-pick").hidden = !voices.length;  // a synthesizer whose voice can be chosen (espeak)
  for (const choice of ["identity", "hair"]) {  // the looks the animator offers (the fitted head)
    const values = (detail.looks || {})[choice] || [];
    $(choice).replaceChildren(...values.map((name) => new Option(name, name, false, name === face.look[choice])));
    $(`${choice}-pick`).hidden = !values.length;
  }
});
face.addEventListener("voice", ({detail}) => { stats.voice = detail.name; $("voice").value = detail.name; });
function showTalk() {
  $("talk").textContent = face.mic ? "Stop talking" : "Talk";
  $("talk").setAttribute("aria-pressed", face.mic ? "true" : "false");
}
face.addEventListener("listening", ({detail}) => {
  // the server stopped hearing this page (it ended, or another microphone took over)
  if (face.mic && !(detail.on && detail.source === "page")) face.microphone(false).then(showTalk);
});
face.addEventListener("partial", ({detail}) => { $("log").textContent = `hearing: ${detail.text}`; });
face.addEventListener("transcript", ({detail}) => {
  $("log").textContent = "";
  remember("you", detail.text, null);
  heardTurn = `heard-${++chats}`;  // its answer's sentences come with no ref: they join this
});
face.addEventListener("barge_in", () => { $("log").textContent = "(you spoke over the face: it stopped)"; });
face.addEventListener("audio", () => {
  $("start").hidden = true;
  if (stats.state === "connected") $("state").textContent = "connected";
});
face.addEventListener("started", ({detail}) => utterances.push({id: detail.id, time: detail.time}));
face.addEventListener("word", ({detail}) => addWord(detail));
face.addEventListener("emotion", ({detail}) => { $("emotion").value = detail.name; });
face.addEventListener("error", ({detail}) => { $("log").textContent = `error: ${detail.message}`; });
face.addEventListener("queued", ({detail}) => {
  // a sentence of the face's answer to a chat: its emotion markers are shown on the face,
  // not in the words
  const words = (detail.text || "").replace(/\[[^\]]*\]/g, "").replace(/\s+/g, " ").trim();
  // a chat turn of this page's, or of what the microphone heard (sent to everyone, no ref)
  const ref = typeof detail.ref === "string" && detail.ref.startsWith("chat-") ? detail.ref : detail.ref == null ? heardTurn : null;
  if (words && ref) remember("face", words, ref);
  else if (detail.text) $("log").textContent = detail.text;
});
face.onframe = showCaption;

function addWord(m) {
  // words come when their sound is heard at the server; the page hears it its delay later
  const el = document.createElement("span");
  el.textContent = m.text + " ";
  $("caption").appendChild(el);
  captions.push({el, time: m.time, end: m.end, record: m.record, id: m.id});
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

function orbitWithTheMouse() {  // drag to turn the head's view, wheel to zoom, double-click to reset
  const canvas = $("face");
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = {x: e.clientX, y: e.clientY, ...face.orbit}; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (drag) face.camera({yaw: drag.yaw - (e.clientX - drag.x) * 0.3, pitch: drag.pitch + (e.clientY - drag.y) * 0.3, zoom: drag.zoom});
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    face.camera({...face.orbit, zoom: face.orbit.zoom * Math.exp(-e.deltaY * 0.001)});
  }, {passive: false});
  canvas.addEventListener("dblclick", () => face.camera({}));
}

function setUp() {
  $("start").onclick = () => face.startAudio();
  $("say-form").onsubmit = (e) => { e.preventDefault(); face.say($("say-text").value); };
  $("chat-form").onsubmit = (e) => {
    e.preventDefault();
    const text = $("chat-text").value.trim();
    if (!text) return;
    const ref = `chat-${++chats}`;
    face.chat(text, ref); remember("you", text, null); $("chat-text").value = "";
  };
  $("interrupt").onclick = () => face.interrupt();
  $("talk").onclick = () => face.microphone(!face.mic).then(showTalk, (error) => { $("log").textContent = `microphone: ${error.message}`; });
  const setEmotion = () => face.setEmotion($("emotion").value, Number($("intensity").value) / 100);
  $("emotion").onchange = setEmotion;
  $("intensity").onchange = setEmotion;  // the slider alone sets the emotion shown at its new strength
  $("voice").onchange = () => face.setVoice($("voice").value);
  $("view").onchange = () => face.camera(VIEWS[$("view").value]);
  for (const choice of ["identity", "hair"]) {
    $(choice).onchange = () => {
      $("log").textContent = `dressing the face (${choice}: ${$(choice).value})…`;
      face.setLook({[choice]: $(choice).value}).then(
        () => { $("log").textContent = ""; },
        (error) => { $("log").textContent = error.message; $(choice).value = face.look[choice]; },
      );
    };
  }
  orbitWithTheMouse();
  // for tests and the console
  window.mimikaFace = face;
  window.mimikaSend = (message) => face.send(message);
  window.mimikaPose = (values) => face.pose(values);
  window.mimikaAudioContext = () => face.audio && face.audio.context;
  window.mimikaAudioLast = () => face.audio && face.audio.last;  // the worklet's latest report
  face.load().then(() => face.connect()).catch((error) => {
    stats.errors.push({message: String(error)});
    face.setState("failed", `cannot draw the face: ${error.message}`);
  });
}

setUp();
