description: Speaks live in a window with sound (mimika say); audio.use null runs without a sound card.
synthesizer: {use: espeak, voice: en-us, rate: 170}
mapper: {use: visemes, coarticulation: dominance}
animator: {use: nurbs, model: head, tessellation: 64}
renderer: {use: window, size: [640, 640], fps: 60, camera: {distance: 0.58, target: [0, 0.005, 0]}}
audio: {use: pulse}  # falls back to sounddevice (PortAudio) where no PulseAudio server answers
live: {fps: 60}
