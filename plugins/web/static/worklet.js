// Mimika's audio on the page: PCM chunks placed at their media sample, played on the
// AudioContext's clock. Output frame f plays media sample f + offset; the main thread
// sets the offset (where the page's media timeline stands against the server's) and
// hears back, every few render quanta, which media sample went out at which frame.
//
// Audio that comes after its time is played, not dropped (a busy machine: docs/web.md,
// "Playout"): the worklet moves its own offset back so the late chunk plays now (at once
// when sound is playing, after RESYNC_MARGIN from silence), and says so ("resync", by
// how many samples); the main thread plays that much further behind the server from then
// on. Every SLACK_SECONDS it reports the least time to spare a chunk came with, by which
// the main thread shrinks the delay again once the machine calms.
"use strict";

const RESYNC_MARGIN = 0.05;  // seconds of room a resync from silence leaves for the next chunks
const SLACK_SECONDS = 2;
const MIN_FADE_SECONDS = 0.005;  // an interrupt's shortest ramp to silence

class MimikaPlayer extends AudioWorkletProcessor {
  constructor() {
    super();
    this.chunks = [];      // {start, samples: Float32Array}, sorted by start
    this.offset = null;    // media sample = context frame + offset
    this.fade = null;      // {from, length}: a linear ramp to silence from media sample `from`
    this.decoding = false;  // Opus: decoded audio comes from the decoder's port, after its own queue
    this.fenced = true;    // false from a fade until the decoder's fence (what it decoded before is stale)
    this.silentFrom = Infinity;  // media samples at or after this are muted (after a fade)
    this.played = -Infinity;  // the media sample after the last one played
    this.quanta = 0;
    this.slack = Infinity;  // least samples to spare of the chunks that came since the last report
    this.peak = 0;  // the loudest sample played since the last "played" report
    this.received = 0;  // samples given to it, and played (of those: a late one dropped is missing)
    this.heard = 0;
    this.port.onmessage = (event) => this.receive(event.data);
  }

  receive(message) {
    if (message.type === "port") {  // decoded Opus comes straight from the decoding worker
      message.port.onmessage = (event) => this.receive(event.data);
      this.decoding = true;
    } else if (message.type === "fence") {  // the decoder dropped what it had when the fade came
      this.fenced = true;
    } else if (message.type === "audio") {
      const chunk = {start: message.start, samples: message.samples};
      if (chunk.start >= this.silentFrom) {
        // new speech after a fade; from the decoder, only after its fence: audio decoded
        // before it is the faded utterance's, which the page's fade overtook on its way here
        if (!this.fenced) return;
        this.silentFrom = Infinity;
        this.fade = null;  // its ramp is over: left in place it silenced every later sample
      }
      this.received += chunk.samples.length;
      let i = this.chunks.length;
      while (i > 0 && this.chunks[i - 1].start > chunk.start) i--;
      this.chunks.splice(i, 0, chunk);
      if (this.offset !== null) {
        this.slack = Math.min(this.slack, chunk.start - (currentFrame + this.offset));
        this.keepLate();
      }
    } else if (message.type === "clear") {  // a new connection: nothing queued is still wanted
      this.chunks = [];
      this.played = -Infinity;  // its media timeline starts again
      this.fade = null;
      this.silentFrom = Infinity;
      this.fenced = true;
    } else if (message.type === "offset") {
      this.offset = message.offset;
      this.keepLate();
    } else if (message.type === "fade") {
      // fade from what is playing now, drop what is queued after it. The ramp ends at the
      // context frame the page asked for (`until`), however late a busy main thread got the
      // message here, and is never shorter than MIN_FADE_SECONDS (a click)
      const offset = this.offset ?? 0;  // media sample = context frame + offset
      const now = currentFrame + offset;
      const from = Math.max(now, message.from ?? now);
      const shortest = Math.round(MIN_FADE_SECONDS * sampleRate);
      const asked = message.until === undefined ? message.length : message.until + offset - from;
      const length = Math.max(shortest, Math.min(message.length, asked));
      this.fade = {from, length};
      this.silentFrom = from + length;
      this.fenced = !this.decoding;  // Opus: the decoder's fence is still to come
      this.chunks = this.chunks.filter((c) => c.start < this.silentFrom);
      // where the fade starts and ends as context frames (the page measures what is heard), and
      // whether anything was left to fade: a stream starved when the fade came plays nothing
      // more, so no sound turns to silence after it
      const idle = !this.audible && !this.chunks.some((c) => c.start + c.samples.length > Math.max(now, this.played));
      this.port.postMessage({kind: "faded", frame: currentFrame, from: from - offset, end: this.silentFrom - offset, idle});
    }
  }

  keepLate() {
    // the first chunk not yet played through starts before the sample going out now: play it
    const now = currentFrame + this.offset;
    const late = this.chunks.find((c) => c.start + c.samples.length > this.played && c.start < this.silentFrom);
    if (!late || late.start >= now) return;
    const from = Math.max(late.start, this.played);  // never play a sample twice
    const target = this.audible ? from : from - Math.round(RESYNC_MARGIN * sampleRate);
    if (target >= now) return;
    const offset = target - currentFrame;
    this.port.postMessage({kind: "resync", frame: currentFrame, offset, by: this.offset - offset});
    this.offset = offset;
  }

  process(inputs, outputs) {
    const out = outputs[0][0];
    const frames = out.length;
    out.fill(0);
    if (this.offset === null) return true;
    const first = currentFrame + this.offset;
    const last = first + frames;
    while (this.chunks.length && this.chunks[0].start + this.chunks[0].samples.length <= first) {
      this.chunks.shift();
    }
    let audible = false, peak = this.peak;
    for (const chunk of this.chunks) {
      if (chunk.start >= last) break;
      const lo = Math.max(chunk.start, first, this.played);
      const hi = Math.min(chunk.start + chunk.samples.length, last, this.silentFrom);
      for (let s = lo; s < hi; s++) {
        let v = chunk.samples[s - chunk.start];
        if (this.fade && s >= this.fade.from) v *= Math.max(0, 1 - (s - this.fade.from + 1) / this.fade.length);
        out[s - first] = v;
        peak = Math.max(peak, Math.abs(v));
        audible = true;
      }
      if (hi > lo) { this.played = hi; this.heard += hi - lo; }
    }
    for (let c = 1; c < outputs[0].length; c++) outputs[0][c].set(out);
    this.peak = peak;
    if (++this.quanta % 4 === 0 || audible !== this.audible) {
      // frame -> media sample actually played, whether it held sound, and the loudest sample
      // played since the last report
      this.port.postMessage({kind: "played", frame: currentFrame, sample: first, audible, queued: this.chunks.length,
        received: this.received, heard: this.heard, peak});
      this.peak = 0;
    }
    this.audible = audible;
    if (this.quanta % Math.round(SLACK_SECONDS * sampleRate / frames) === 0 && this.slack !== Infinity) {
      this.port.postMessage({kind: "slack", samples: this.slack});
      this.slack = Infinity;
    }
    return true;
  }
}

registerProcessor("mimika-player", MimikaPlayer);

// The page's microphone for the server's listener: the input taken to 16 kHz (a box
// filter over each output sample's span, then linear steps: speech has little above
// 8 kHz) and posted as int16 in 20 ms pieces, which the page sends as binary frames.
const MIC_RATE = 16000;
const MIC_PIECE = 320;

class MimikaMicrophone extends AudioWorkletProcessor {
  constructor() {
    super();
    this.step = sampleRate / MIC_RATE;  // input samples per output sample
    this.at = 0;  // position of the next output sample in the input since the last piece
    this.tail = new Float32Array(0);
    this.piece = new Int16Array(MIC_PIECE);
    this.filled = 0;
  }

  process(inputs) {
    const input = inputs[0] && inputs[0][0];
    if (!input) return true;
    const data = new Float32Array(this.tail.length + input.length);
    data.set(this.tail); data.set(input, this.tail.length);
    const half = Math.max(0, Math.floor(this.step / 2));
    let at = this.at;
    while (at + half + 1 < data.length) {
      const centre = Math.floor(at);
      let sum = 0, n = 0;
      for (let k = Math.max(0, centre - half); k <= centre + half; k++) { sum += data[k]; n++; }
      this.piece[this.filled++] = Math.max(-32768, Math.min(32767, Math.round(sum / n * 32767)));
      if (this.filled === MIC_PIECE) {
        this.port.postMessage(this.piece.slice().buffer);
        this.filled = 0;
      }
      at += this.step;
    }
    const keep = Math.max(0, Math.floor(at) - half);
    this.tail = data.slice(keep);
    this.at = at - keep;
    return true;
  }
}

registerProcessor("mimika-mic", MimikaMicrophone);
