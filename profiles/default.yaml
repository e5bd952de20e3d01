description: The main job. Speaks with espeak-ng and writes an MP4 (H.264 + AAC); no display or sound card needed.
synthesizer: {use: espeak, voice: en-us, rate: 170}
mapper: {use: visemes, coarticulation: dominance}
# Tessellation 64: the fitted face at 90 x 90 vertices and the scalp at 51 x 51 (their shares, 1.4
# and 0.8); at 640 x 640 it looks as 80 does, with a quarter fewer triangles (tools/bench_face.py).
animator: {use: nurbs, model: head, tessellation: 64}
# A portrait: the face and the top of the neck fill the frame, as in a video call.
renderer: {use: video, path: out.mp4, size: [640, 640], fps: 30, camera: {distance: 0.58, target: [0, 0.005, 0]}}
audio: {use: "null"}
