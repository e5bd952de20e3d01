description: The main job. Speaks with espeak-ng and writes an MP4 (H.264 + AAC); no display or sound card needed.
synthesizer: {use: espeak, voice: en-us, rate: 170}
mapper: {use: visemes, coarticulation: dominance}
# Tessellation 64: the fitted face from a 129 x 129 grid and the scalp from 65 x 65 (their shares
# of 64, 1.4 and 0.8, rounded up to 2^k + 1), drawn adaptively: triangles merged while within a
# pixel and 4 degrees of the surface in every pose, the teeth and gums decimated to 40%
# (animator.detail, mesh_share; tools/picture_guard.py holds the picture to the reference).
animator: {use: nurbs, model: head, tessellation: 64}
# A portrait: the face and the top of the neck fill the frame, as in a video call.
renderer: {use: video, path: out.mp4, size: [640, 640], fps: 30, camera: {distance: 0.58, target: [0, 0.005, 0]}}
audio: {use: "null"}
