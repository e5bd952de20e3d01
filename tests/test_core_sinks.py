"""The core wav sink keeps what was heard: an interrupt's fade starts at the sample heard now."""

from __future__ import annotations

import time

import numpy as np

from pipeline.audio import read_wav
from pipeline.events import AudioChunk
from plugins.core.sinks import WavSink


def test_fade_out_starts_where_the_wall_clock_is(tmp_path):
    sink = WavSink(WavSink.Config(path=str(tmp_path / "fade.wav")))
    sink.open(22050)
    sink.write(AudioChunk(np.full(22050, 0.5, np.float32), 0, 22050))
    time.sleep(0.3)
    ended = sink.fade_out(0.02)
    sink.close()
    samples, rate = read_wav(tmp_path / "fade.wav")
    assert 0.3 <= len(samples) / rate < 0.45
    assert ended == len(samples) and abs(samples[-1]) < 0.05
