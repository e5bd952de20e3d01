description: The live assistant (mimika chat, mimika serve) in a window, through the speakers.
# A server lives for hours: reloading libespeak-ng per utterance (repeatable output) keeps
# ~2 KB that dlclose does not give back each time, 0.2 MB/s under a say/interrupt storm.
synthesizer: {use: espeak, voice: en-us, rate: 170, repeatable: false}
mapper: {use: visemes, coarticulation: dominance}
# As the `say` profile: 64 x 64 vertices keep a pose to a few ms, so frames stay on time.
animator: {use: nurbs, model: head, tessellation: 64}
renderer: {use: window, size: [640, 640], title: Mimika, camera: {distance: 0.58, target: [0, 0.005, 0]}}
audio: {use: pulse}  # falls back to sounddevice (PortAudio) where no PulseAudio server answers
live: {fps: 60}
