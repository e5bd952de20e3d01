description: Test stages only (tests/testdist), written to a WAV.
synthesizer: {use: tone}
mapper: {use: open}
animator: {use: triangle}
renderer: {use: "null", fps: 25}
audio: {use: wav, path: tone.wav}
