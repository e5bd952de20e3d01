"""The sounddevice sink against a real PulseAudio null sink: what is heard is what was
written, the clock is the DAC's, underruns are counted, failures are one line."""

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
from mimika.pipeline.events import AudioChunk
from mimika.plugins.sounddevice_sink.sink import SounddeviceSink

RATE = 22050
pulse = pulse_server.pulse


def test_what_is_heard_is_what_was_written(pulse, tmp_path):
    # a deep buffer: this machine's VM stalls for up to 160 ms now and then, which a 50 ms
    # buffer turns into a gap; this test is about the path, not about riding out stalls
    config = SounddeviceSink.Config(device="auto", latency=0.25, log=str(tmp_path / "blocks.jsonl"))
    sink = SounddeviceSink(config)
    sink.open(RATE)
    try:
        assert sink.device_name != "null (fallback)"
        recorder = pulse.record()
        recorder.wait_started()
        signal = chirp(1.5)
        start = play(sink, signal)
        deadline = time.monotonic() + 10
        while sink.clock.now() < (start + len(signal)) / RATE + 0.1 and time.monotonic() < deadline:
            time.sleep(0.02)
        recorded = recorder.stop()
        underruns = sink.underruns
        late = sink.late_samples
    finally:
        sink.close()
    _, ncc = align(recorded, signal)
    assert ncc >= 0.99, f"heard audio differs from what was written (ncc {ncc:.4f})"
    assert underruns == 0 and late == 0
    assert_block_log_whole(tmp_path / "blocks.jsonl", len(signal))


def test_clock_is_the_dac_and_runs_at_the_audio_rate(pulse):
    sink = SounddeviceSink()
    sink.open(RATE)
    try:
        readings, rate = watch_clock(sink)
        cursor = sink.buffer.cursor
        _start, dac, _ = sink.clock._anchor
    finally:
        sink.close()
    assert all(b >= a for a, b in itertools.pairwise(readings)), "the clock went back"
    assert abs(rate - 1.0) < 0.05
    assert readings[-1] <= cursor / RATE, "the clock ran past the audio handed to the device"
    assert dac > time.monotonic() - 1.0, "the DAC time is not on the monotonic clock"


def test_underrun_is_counted_when_data_is_missing_mid_utterance(pulse):
    sink = SounddeviceSink()
    sink.open(RATE)
    try:
        start = sink.next_free_sample()
        sink.hold(start)
        sink.write(AudioChunk(chirp(0.1), start, RATE))
        time.sleep(0.4)  # the utterance is still open but nothing more comes
        assert sink.underruns > 0
        sink.release()
        before = sink.underruns
        time.sleep(0.2)
        assert sink.underruns == before, "silence after an utterance is no underrun"
    finally:
        sink.close()


def test_fade_out_ends_the_sound_within_30_ms(pulse):
    sink = SounddeviceSink()
    sink.open(RATE)
    try:
        recorder = pulse.record()
        recorder.wait_started()
        play(sink, np.full(RATE * 2, 0.5, np.float32))
        time.sleep(0.5)
        end = sink.fade_out(0.02)
        cursor = sink.buffer.cursor
        time.sleep(0.4)
        recorded = recorder.stop()
    finally:
        sink.close()
    assert end - cursor <= int(0.03 * RATE)
    loud = np.flatnonzero(np.abs(recorded) > 0.01)
    tail = recorded[loud[-1] - int(0.02 * RATE) : loud[-1] + 1]
    assert np.all(np.diff(np.abs(tail)) <= 1e-3), "the fade is not a ramp down"
    assert len(loud) < 1.0 * RATE, "audio kept playing after fade_out"


def test_named_device_that_is_missing_names_the_null_sink_option(pulse):
    sink = SounddeviceSink(SounddeviceSink.Config(device="no such card"))
    with pytest.raises(StageError, match=r"audio.use: null"):
        sink.open(RATE)


def test_no_device_auto_falls_back_to_null_with_one_line(tmp_path):
    require_pulse()
    code = (
        "import logging, time; logging.basicConfig(level=logging.WARNING, format='%(message)s')\n"
        "from mimika.plugins.sounddevice_sink.sink import SounddeviceSink\n"
        "from mimika.pipeline.events import AudioChunk\n"
        "import numpy as np\n"
        "s = SounddeviceSink(); s.open(22050); s.write(AudioChunk(np.zeros(2205, np.float32), 0, 22050))\n"
        "time.sleep(0.2); print('clock', s.clock.now() > 0.1, s.device_name); s.close()\n"
    )
    env = {"PULSE_SERVER": f"unix:{tmp_path}/none", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "clock True null (fallback)" in result.stdout
    lines = [line for line in result.stderr.splitlines() if "null sink" in line]
    assert len(lines) == 1 and "auto" in lines[0]


def test_device_lost_mid_utterance_stops_the_driver_with_one_line():
    sink = SounddeviceSink()
    raised, driver = lose_server_mid_utterance(sink)
    assert isinstance(raised, StageError) and re.search(
        r"stopped during playback.*audio.use: null", str(raised)
    ), raised
    assert "\n" not in str(driver.error)
    assert sink._stream is None and sink.buffer is None, "the stream was not closed"
    assert not [t for t in threading.enumerate() if t.name.startswith("mimika-")]
