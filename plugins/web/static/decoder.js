// Opus packets to PCM off the page's main thread (WebCodecs in a worker): the decoded
// samples go straight to the AudioWorklet through the port the page hands over, so a
// main thread busy drawing delays neither the decoding nor the audio.
"use strict";

let worklet = null, decoder = null, rate = 48000;

function fresh() {  // one decoder per run of audio (an utterance), as the server encodes it
  decoder = new AudioDecoder({
    output: (data) => {
      const samples = new Float32Array(data.numberOfFrames);
      data.copyTo(samples, {planeIndex: 0, format: "f32-planar"});
      worklet.postMessage({type: "audio", start: Math.round(data.timestamp / 1e6 * rate), samples}, [samples.buffer]);
      data.close();
    },
    error: (error) => postMessage({error: String(error)}),
  });
  decoder.configure({codec: "opus", sampleRate: rate, numberOfChannels: 1});
}

onmessage = (event) => {
  const m = event.data;
  if (m.type === "port") {
    worklet = m.port;
    rate = m.rate;
  } else if (m.type === "fade") {
    // an interrupt: what is still being decoded was sent before it, so it is dropped, and the
    // fence tells the worklet that decoded audio after it is new speech (audio decoded before
    // it, reaching the worklet after the page's fade, is the faded utterance's)
    if (decoder) decoder.reset();
    decoder = null;
    if (worklet) worklet.postMessage({type: "fence"});
  } else if (m.type === "packet") {
    if (m.first || !decoder) fresh();
    decoder.decode(new EncodedAudioChunk({type: "key", timestamp: Math.round(m.time * 1e6), data: m.data}));
  }
};
