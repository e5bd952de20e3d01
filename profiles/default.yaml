description: The main job. Speaks with espeak-ng and writes an MP4 (H.264 + AAC); no display or sound card needed.
synthesizer: {use: espeak, voice: en-us, rate: 170}
mapper: {use: visemes, coarticulation: dominance}
animator: {use: nurbs, model: head, tessellation: 96}
renderer: {use: video, path: out.mp4, size: [640, 640], fps: 30}
audio: {use: "null"}
