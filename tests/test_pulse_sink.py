"""The `pulse` sink against a real PulseAudio server: what is heard is what was written,
utterances start and interrupts fade right after the sample being heard (not after the
deep queue), the clock is the server's, a lost server is one line."""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
import threading
import time

import numpy as np
import pulse_server
import pytest
from pulse_server import (
    align,
    assert_block_log_whole,
    chirp,
    lose_server_mid_utterance,
    play,
    require_pulse,
    watch_clock,
)

from mimika.pipeline.errors import StageError
from mimika.plugins.pulse_sink.sink import PulseSink

RATE = 22050
pulse = pulse_server.pulse


def wait_until_heard(sink: PulseSink, sample: int, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while sink.clock.now() * RATE < sample and time.monotonic() < deadline:
        time.sleep(0.005)


def test_what_is_heard_is_what_was_written(pulse, tmp_path):
    sink = PulseSink(PulseSink.Config(log=str(tmp_path / "blocks.jsonl")))
    sink.open(RATE)
    try:
        assert sink.device_name == pulse_server.SINK
        recorder = pulse.record()
        recorder.wait_started()
        signal = chirp(1.5)
        start = play(sink, signal)
        wait_until_heard(sink, start + len(signal) + RATE // 10)
        recorded = recorder.stop()
        underruns, late = sink.underruns, sink.late_samples
    finally:
        sink.close()
    _, ncc = align(recorded, signal)
    assert ncc >= 0.99, f"heard audio differs from what was written (ncc {ncc:.4f})"
    assert underruns == 0 and late == 0
    assert_block_log_whole(tmp_path / "blocks.jsonl", len(signal))


def test_an_utterance_starts_right_after_what_is_heard_not_after_the_queue(pulse):
    sink = PulseSink()
    sink.open(RATE)
    try:
        recorder = pulse.record()
        recorder.wait_started()
        time.sleep(0.3)
        heard = sink.clock.now() * RATE
        signal = chirp(0.5, seed=3)
        start = play(sink, signal)
        queued_to = sink.buffer.cursor
        wait_until_heard(sink, start + len(signal) + RATE // 10)
        recorded = recorder.stop()
        late = sink.late_samples
    finally:
        sink.close()
    config = PulseSink.Config()
    assert queued_to - heard > 0.1 * RATE, "the server's queue is not deep"
    assert start - heard <= (config.margin + config.lead + 0.01) * RATE, "the utterance waited for the queue"
    _, ncc = align(recorded, signal)
    assert ncc >= 0.99 and late == 0, f"the rewritten start was not heard whole (ncc {ncc:.4f})"


def test_fade_out_is_heard_as_a_ramp_right_after_the_call(pulse):
    sink = PulseSink()
    sink.open(RATE)
    try:
        recorder = pulse.record()
        recorder.wait_started()
        signal = chirp(3.0, seed=4)
        start = play(sink, signal)
        wait_until_heard(sink, start + RATE // 2)
        heard = sink.clock.now() * RATE
        end = sink.fade_out(0.02)
        time.sleep(0.6)
        recorded = recorder.stop()
    finally:
        sink.close()
    assert end - heard <= 0.03 * RATE, "the fade ends later than 30 ms after the call"
    fade = int(0.02 * RATE)
    expected = signal[: end - start].copy()
    expected[-fade:] *= np.linspace(1, 0, fade + 1, dtype=np.float32)[1:]
    lag, ncc = align(recorded, expected)
    assert ncc >= 0.99, f"what was heard is not the audio faded where planned (ncc {ncc:.4f})"
    after = recorded[lag + len(expected) : lag + len(expected) + RATE // 2]
    assert np.max(np.abs(after)) < 0.01, "audio kept playing after the fade"


def test_clock_is_the_servers_and_runs_at_the_audio_rate(pulse):
    sink = PulseSink()
    sink.open(RATE)
    try:
        readings, rate = watch_clock(sink)
        cursor = sink.buffer.cursor
    finally:
        sink.close()
    assert all(b >= a for a, b in itertools.pairwise(readings)), "the clock went back"
    assert abs(rate - 1.0) < 0.05
    assert readings[-1] <= cursor / RATE - 0.1, "the clock is not behind the queue it was handed"


def test_a_named_server_that_is_not_there_is_one_line(tmp_path):
    require_pulse()
    sink = PulseSink(PulseSink.Config(server=f"unix:{tmp_path}/none"))
    with pytest.raises(StageError, match=r"audio 'pulse': server .*none.*audio.use: null") as caught:
        sink.open(RATE)
    assert "\n" not in str(caught.value)


def test_no_server_auto_falls_back_to_sounddevice_and_says_so(tmp_path):
    require_pulse()
    code = (
        "import logging, time; logging.basicConfig(level=logging.WARNING, format='%(message)s')\n"
        "from mimika.plugins.pulse_sink.sink import PulseSink\n"
        f"s = PulseSink(PulseSink.Config(log={str(tmp_path / 'blocks.jsonl')!r})); s.open(22050)\n"
        "time.sleep(0.2); print('clock', s.clock.now() > 0.1, s.device_name); s.close()\n"
    )
    env = {"PULSE_SERVER": f"unix:{tmp_path}/none", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "clock True" in result.stdout
    lines = [line for line in result.stderr.splitlines() if "'sounddevice'" in line]
    assert len(lines) == 1 and lines[0].startswith("audio: PulseAudio: "), result.stderr
    blocks = (tmp_path / "blocks.jsonl").read_text().splitlines()
    assert len(blocks) > 10, "the block log was lost in the fallback"


def test_server_lost_mid_utterance_stops_the_driver_with_one_line():
    sink = PulseSink()
    raised, driver = lose_server_mid_utterance(sink)
    assert isinstance(raised, StageError) and re.search(r"connection lost.*audio.use: null", str(raised)), (
        raised
    )
    assert "\n" not in str(driver.error)
    assert sink._connection is None and sink.buffer is None, "the stream was not closed"
    assert not [t for t in threading.enumerate() if t.name.startswith("mimika-")]


def test_short_utterances_back_to_back_follow_each_other(pulse):
    """Both fit in the server's queue, so neither moves the buffer's end: the second must
    still start after the first, and the interrupt's fade must not be overwritten."""
    sink = PulseSink()
    sink.open(RATE)
    try:
        recorder = pulse.record()
        recorder.wait_started()
        first, second = chirp(0.12, seed=5), chirp(0.12, seed=6)
        at_first = play(sink, first)
        at_second = play(sink, second)
        wait_until_heard(sink, at_second + len(second) + RATE // 10)
        recorded = recorder.stop()
        played_third = play(sink, chirp(1.0, seed=7))
        wait_until_heard(sink, played_third + RATE // 4)
        end = sink.fade_out(0.02)
        assert sink.next_free_sample() >= end, "the next utterance would start inside the fade"
    finally:
        sink.close()
    assert at_second >= at_first + len(first), "the second utterance was placed over the first"
    _, ncc = align(recorded, np.concatenate([first, second]))
    assert ncc >= 0.99, f"the two were not heard one after the other (ncc {ncc:.4f})"
