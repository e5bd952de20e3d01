description: The main job. Speaks with espeak-ng and writes an MP4 (H.264 + AAC); no display or sound card needed.
synthesizer: {use: espeak, voice: en-us, rate: 170}
mapper: {use: visemes, coarticulation: dominance}
# 80 x 80 vertices: looks as 96 does, and keeps 60 s of speech under 20 s on 2 cores (tools/bench_main_job.py).
animator: {use: nurbs, model: head, tessellation: 80}
# A portrait: the face and the top of the neck fill the frame, as in a video call.
renderer: {use: video, path: out.mp4, size: [640, 640], fps: 30, camera: {distance: 0.58, target: [0, 0.005, 0]}}
audio: {use: "null"}
