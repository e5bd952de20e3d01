description: Replays a recorded transcription with no synthesizer and no sound card (tests).
synthesizer: {use: replay, transcript: hello.jsonl}
mapper: {use: visemes}
animator: {use: nurbs}
renderer: {use: "null"}
audio: {use: "null"}
