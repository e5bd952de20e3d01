description: The live assistant with no display and no sound card (null renderer, null sink); tests, servers.
extends: assistant
renderer: {use: "null"}
audio: {use: "null"}
# Word and start events are raised by the render loop as the clock passes them: 100 Hz
# keeps them within 10 ms of the audio.
live: {fps: 100}
