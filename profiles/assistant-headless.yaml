description: The live assistant with no display and no sound card (null renderer, null sink); servers, tests.
extends: assistant
# Nothing is shown, so a coarser head (48 x 48 vertices, about 1.5 ms a pose) leaves
# the CPU to synthesis and to the event timer; events do not wait for frames.
animator: {tessellation: 48}
renderer: {use: "null"}
audio: {use: "null"}
live: {fps: 30}
