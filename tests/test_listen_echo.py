"""The echo gate on its own, frame by frame: Mimika's voice heard back never barges in, also
when a new reply starts and the sink's clock places its first samples a little late."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from mimika.plugins.listen.echo import BLOCK_SECONDS, EchoGate, OutputReference

RATE = 16000
ECHO_GAIN, ECHO_DELAY = 0.3, 0.02


class SteeredReference(OutputReference):
    """The real reference, with the clock's media time for a capture time set by the test."""

    def __init__(self) -> None:
        super().__init__(SimpleNamespace())
        self.lag = 0.0
        """Seconds the sink's clock runs behind what the loudspeaker plays."""

    def media_at(self, captured: float) -> float:
        return captured - self.lag


def speech(seconds: float, seed: int) -> np.ndarray:
    """Syllable-like bursts: loudness that rises and falls four times a second."""
    t = np.arange(int(seconds * RATE)) / RATE
    envelope = 0.25 * np.abs(np.sin(2 * np.pi * 2.0 * t)) + 0.02
    return (envelope * np.random.default_rng(seed).standard_normal(len(t))).astype(np.float32)


def play(reference: SteeredReference, start: float, samples: np.ndarray) -> None:
    reference.played(SimpleNamespace(start_sample=round(start * RATE), samples=samples, sample_rate=RATE))


def hear(gate: EchoGate, output: np.ndarray, start: float, stop: float) -> list[float]:
    """Frames of the microphone from `start` to `stop` (s): the echo of `output` only; the
    barge-ins the gate raised."""
    barges = []
    block = round(BLOCK_SECONDS * RATE)
    for index in range(round(start / BLOCK_SECONDS), round(stop / BLOCK_SECONDS)):
        at = index * block - round(ECHO_DELAY * RATE)
        frame = output[max(0, at) : max(0, at + block)] * ECHO_GAIN if at >= 0 else np.zeros(0)
        rms = float(np.sqrt(np.mean(frame**2))) if len(frame) else 0.0
        _, barge, onset = gate.frame(rms, rms > 0.01, index * BLOCK_SECONDS)
        if barge:
            barges.append(onset)
    return barges


def test_a_reply_after_silence_does_not_barge_in_though_the_clock_lags():
    reference = SteeredReference()
    gate = EchoGate(reference)
    output = np.zeros(10 * RATE, np.float32)
    output[: 3 * RATE] = speech(3.0, 1)  # the first reply: the gate learns the echo's path
    play(reference, 0.0, output[: 3 * RATE])
    assert hear(gate, output, 0.0, 3.5) == []
    assert gate.echo_delay is not None and abs(gate.echo_delay - ECHO_DELAY) <= 0.02
    output[5 * RATE : 8 * RATE] = speech(3.0, 2)  # the next reply, placed 0.15 s late by the clock
    play(reference, 5.0, output[5 * RATE : 8 * RATE])
    reference.lag = 0.15
    assert hear(gate, output, 3.5, 8.0) == []


def test_the_user_over_a_reply_still_barges_in():
    reference = SteeredReference()
    gate = EchoGate(reference)
    output = speech(4.0, 3)
    play(reference, 0.0, output)
    user = np.zeros_like(output)
    user[2 * RATE : 3 * RATE] = 4 * speech(1.0, 4)  # 2 s in, far louder than the echo
    assert hear(gate, output + user / ECHO_GAIN, 0.0, 4.0)[0] >= 2.0
