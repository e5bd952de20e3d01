// Mimika's audio on the page: PCM chunks placed at their media sample, played on the
// AudioContext's clock. Output frame f plays media sample f + offset; the main thread
// sets the offset (where the page's media timeline stands against the server's) and
// hears back, every few render quanta, which media sample went out at which frame.
"use strict";

class MimikaPlayer extends AudioWorkletProcessor {
  constructor() {
    super();
    this.chunks = [];      // {start, samples: Float32Array}, sorted by start
    this.offset = null;    // media sample = context frame + offset
    this.fade = null;      // {from, length}: a linear ramp to silence from media sample `from`
    this.silentFrom = Infinity;  // media samples at or after this are muted (after a fade)
    this.quanta = 0;
    this.port.onmessage = (event) => this.receive(event.data);
  }

  receive(message) {
    if (message.type === "port") {  // decoded Opus comes straight from the decoding worker
      message.port.onmessage = (event) => this.receive(event.data);
    } else if (message.type === "audio") {
      const chunk = {start: message.start, samples: message.samples};
      if (chunk.start >= this.silentFrom) this.silentFrom = Infinity;  // new speech after a fade
      let i = this.chunks.length;
      while (i > 0 && this.chunks[i - 1].start > chunk.start) i--;
      this.chunks.splice(i, 0, chunk);
    } else if (message.type === "clear") {  // a new connection: nothing queued is still wanted
      this.chunks = [];
      this.fade = null;
      this.silentFrom = Infinity;
    } else if (message.type === "offset") {
      this.offset = message.offset;
    } else if (message.type === "fade") {
      // fade from what is playing now over `length` samples, drop what is queued after it
      const now = currentFrame + (this.offset ?? 0);
      const from = Math.max(now, message.from ?? now);
      this.fade = {from, length: message.length};
      this.silentFrom = from + message.length;
      this.chunks = this.chunks.filter((c) => c.start < this.silentFrom);
      // where the fade starts and ends as context frames (the page measures what is heard)
      this.port.postMessage({kind: "faded", frame: currentFrame, from: from - (this.offset ?? 0),
        end: this.silentFrom - (this.offset ?? 0)});
    }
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
    let audible = false;
    for (const chunk of this.chunks) {
      if (chunk.start >= last) break;
      const lo = Math.max(chunk.start, first);
      const hi = Math.min(chunk.start + chunk.samples.length, last, this.silentFrom);
      for (let s = lo; s < hi; s++) {
        let v = chunk.samples[s - chunk.start];
        if (this.fade && s >= this.fade.from) v *= Math.max(0, 1 - (s - this.fade.from + 1) / this.fade.length);
        out[s - first] = v;
        audible = true;
      }
    }
    for (let c = 1; c < outputs[0].length; c++) outputs[0][c].set(out);
    if (++this.quanta % 4 === 0 || audible !== this.audible) {
      // frame -> media sample actually played, and whether it held sound
      this.port.postMessage({kind: "played", frame: currentFrame, sample: first, audible, queued: this.chunks.length});
    }
    this.audible = audible;
    return true;
  }
}

registerProcessor("mimika-player", MimikaPlayer);
