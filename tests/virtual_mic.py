"""A virtual microphone on a private PulseAudio server (tests/pulse_server.py): a null sink
`mic` whose monitor is the microphone, WAV files played into it by `paplay` (the user
speaking), and optionally Mimika's own voice looped back into it from the `mimika_null`
sink it plays to, attenuated as a loudspeaker heard across a room would be."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from pulse_server import SINK, PulseServer

MIC = "mic"
MIC_SOURCE = f"{MIC}.monitor"


def require_paplay() -> None:
    if shutil.which("paplay") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("the virtual microphone needs paplay under CI (pulseaudio-utils)")
        pytest.skip("the virtual microphone needs paplay (pulseaudio-utils)")


class VirtualMic:
    def __init__(self, server: PulseServer) -> None:
        self.server = server
        self.env = {**os.environ, **server.env}
        self.players: list[subprocess.Popen] = []
        self._pactl("load-module", "module-null-sink", f"sink_name={MIC}", "rate=16000", "channels=1")
        self._pactl("set-default-sink", SINK)
        self.loopback: str | None = None

    def _pactl(self, *args: str) -> str:
        done = subprocess.run(["pactl", *args], env=self.env, capture_output=True, text=True, timeout=20)
        if done.returncode != 0:
            raise RuntimeError(f"pactl {' '.join(args)}: {done.stderr.strip()}")
        return done.stdout.strip()

    def echo(self, gain_db: float = -10.0, latency_ms: int = 30) -> None:
        """Mimika's sink (`mimika_null`) heard by the microphone, `gain_db` down, after about
        `latency_ms`."""
        self._pactl("set-source-volume", f"{SINK}.monitor", f"{gain_db}dB")
        self.loopback = self._pactl(
            "load-module", "module-loopback", f"source={SINK}.monitor", f"sink={MIC}",
            f"latency_msec={latency_ms}", "source_dont_move=true", "sink_dont_move=true",
        )  # fmt: skip

    def say(self, wav: Path, volume: float = 1.0) -> subprocess.Popen:
        """Play `wav` into the microphone (returns at once; the process ends with the file)."""
        command = ["paplay", "-d", MIC, f"--volume={round(volume * 65536)}", "--latency-msec=20", str(wav)]
        player = subprocess.Popen(command, env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.players.append(player)
        return player

    def close(self) -> None:
        for player in self.players:
            if player.poll() is None:
                player.terminate()
            player.wait(10)
            if player.stderr is not None:
                player.stderr.close()


def speech_span(samples: np.ndarray, rate: int, fraction: float = 0.2) -> tuple[float, float]:
    """Seconds from the file's start to its first and last 10 ms above `fraction` of its
    loudest 10 ms (RMS): above a recording's background noise."""
    block = rate // 100
    usable = len(samples) // block * block
    rms = np.sqrt(np.mean(samples[:usable].reshape(-1, block) ** 2, axis=1))
    loud = np.flatnonzero(rms > fraction * rms.max())
    if not len(loud):
        return 0.0, 0.0
    return loud[0] * block / rate, (loud[-1] + 1) * block / rate


def capture_time_of(listener, reference: np.ndarray, offset: float, after: float = 0.0) -> float:
    """When `offset` seconds into `reference` (16 kHz float) reached the microphone: the
    reference found by cross-correlation in what the listener kept (keep_audio) since
    monotonic time `after` (when it was played)."""
    from pulse_server import align

    samples, starts, times = listener.captured_audio()
    first = int(starts[max(0, int(np.searchsorted(times, after)) - 1)])
    heard = samples[first:].astype(np.float32) / 32768.0
    lag, ncc = align(heard, reference)
    lag += first
    assert ncc > 0.3, f"the played speech is not in what the microphone captured (ncc {ncc:.2f})"
    index = lag + int(offset * 16000)
    block = int(np.searchsorted(starts, index, side="right")) - 1
    return float(times[block] + (index - starts[block]) / 16000)


def wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.02)
