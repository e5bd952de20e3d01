description: The main job with a natural voice (Piper, en_US-joe-medium; the piper extra), exact phoneme times from the model.
extends: default
synthesizer: {use: piper, voice: en_US-joe-medium}
