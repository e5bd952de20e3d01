description: The live assistant (mimika chat, mimika serve) in a window, through the speakers.
synthesizer: {use: espeak, voice: en-us, rate: 170}
mapper: {use: visemes, coarticulation: dominance}
animator: {use: nurbs}
renderer: {use: window, title: Mimika}
audio: {use: sounddevice}
live: {fps: 60}
