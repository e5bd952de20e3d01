"""The core wav sink keeps what was heard: an interrupt's fade starts at the sample heard now."""

from __future__ import annotations

import time

import numpy as np

from mimika.pipeline.audio import read_wav
from mimika.pipeline.events import AudioChunk
from mimika.plugins.core.sinks import WavSink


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


def test_observers_hear_every_write_and_where_a_fade_ends(tmp_path):
    """What a listener's echo gate relies on: the chunks as given, and the fade's end sample."""

    class Heard:
        def __init__(self) -> None:
            self.chunks: list[AudioChunk] = []
            self.fades: list[int] = []

        def played(self, chunk: AudioChunk) -> None:
            self.chunks.append(chunk)

        def faded(self, end_sample: int) -> None:
            self.fades.append(end_sample)

    sink = WavSink(WavSink.Config(path=str(tmp_path / "observed.wav")))
    heard = Heard()
    stop = sink.observe(heard)
    sink.open(22050)
    first = AudioChunk(np.full(4410, 0.5, np.float32), 0, 22050)
    second = AudioChunk(np.full(4410, 0.5, np.float32), 4410, 22050)
    sink.write(first)
    sink.write(second)
    ended = sink.fade_out(0.02)
    stop()
    sink.write(AudioChunk(np.zeros(100, np.float32), ended, 22050))
    sink.close()
    assert len(heard.chunks) == 2 and heard.chunks[0] is first and heard.chunks[1] is second
    assert heard.fades == [ended] and 0 < ended <= 8820
