description: The live assistant (mimika chat, mimika serve) in a window, through the speakers.
synthesizer: {use: espeak, voice: en-us, rate: 170}
mapper: {use: visemes, coarticulation: dominance}
# As the `say` profile: 64 x 64 vertices keep a pose to a few ms, so frames stay on time.
animator: {use: nurbs, model: head, tessellation: 64}
renderer: {use: window, size: [640, 640], title: Mimika}
audio: {use: pulse}  # falls back to sounddevice (PortAudio) where no PulseAudio server answers
live: {fps: 60}
