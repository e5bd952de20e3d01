"""A virtual microphone on a private PulseAudio server (tests/pulse_server.py): a null sink
`mic` whose monitor is the microphone, WAV files played into it by `paplay` (the user
speaking), and optionally Mimika's own voice looped back into it from the `mimika_null`
sink it plays to, attenuated as a loudspeaker heard across a room would be."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO

import numpy as np
from ci import missing
from pulse_server import SINK, PulseServer
from waiting import wait_until

from mimika.pipeline.audio import concat_chunks, write_wav
from mimika.pipeline.runner import build_pipeline, synthesize_all
from mimika.pipeline.text import parse_marked_text

MIC = "mic"
MIC_SOURCE = f"{MIC}.monitor"
WAIT = 60.0


def require_paplay() -> None:
    if shutil.which("paplay") is None:
        missing("the virtual microphone needs paplay (pulseaudio-utils)")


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
    reference's second around `offset` found by cross-correlation in what the listener kept
    (keep_audio) since monotonic time `after` (when it was played)."""
    from pulse_server import align

    samples, starts, times = listener.captured_audio()
    first = int(starts[max(0, int(np.searchsorted(times, after)) - 1)])
    heard = samples[first:].astype(np.float32) / 32768.0
    at = int(offset * 16000)
    begin, end = max(0, at - 8000), min(len(reference), at + 8000)
    lag, ncc = align(heard, reference[begin:end])
    if ncc < 0.3:
        raise AssertionError(f"the played speech is not in what the microphone captured (ncc {ncc:.2f})")
    index = first + lag - begin + at
    block = int(np.searchsorted(starts, index, side="right")) - 1
    return float(times[block] + (index - starts[block]) / 16000)


def wait_for(condition, timeout: float, what: str) -> None:
    wait_until(condition, timeout, what, period=0.02)


class Session:
    """`mimika chat --listen` in-process: a chat over the pulse sink, heard by the mic."""

    def __init__(self, responder: str, typed: str | IO[str] = "", **listen: object) -> None:
        from mimika.pipeline.plugins import load_registry
        from mimika.plugins.assistant import Assistant
        from mimika.plugins.assistant.chat import Chat
        from mimika.plugins.assistant.listening import build_listener
        from mimika.plugins.assistant.responders import build_responder

        registry = load_registry()
        options = {"source": "pulse", "device": MIC_SOURCE, "keep_audio": 60.0, **listen}
        self.listener = build_listener(registry, None, options)
        self.assistant = Assistant.from_profile(
            "assistant-headless", ["audio.use=pulse", f"audio.sink={SINK}"]
        )
        self.lines: list[str] = []
        self.events: list = []
        self.assistant.add_listener(self.events.append)
        self.chat = Chat(
            self.assistant, build_responder(registry, responder), io.StringIO(typed) if isinstance(typed, str) else typed,
            self.lines.append,
            interactive=False, listener=self.listener,
        )  # fmt: skip
        self.finals: list = []
        """The listener's final transcripts, as the chat heard them."""
        heard = self.chat._on_heard
        self.chat._on_heard = lambda event: (
            self.finals.append(event) if event.kind == "final" else None,
            heard(event),
        )  # type: ignore[method-assign]
        self.thread = threading.Thread(target=self.chat.run, daemon=True)

    def __enter__(self) -> Session:
        self.thread.start()
        wait_for(lambda: self.listener._thread is not None, WAIT, "the listener to start")
        return self

    def __exit__(self, *exc: object) -> None:
        self.chat.finished.set()
        self.thread.join(WAIT)
        assert not self.thread.is_alive(), "the chat did not stop"

    def started(self) -> list:
        from mimika.plugins.assistant.events import UtteranceStarted

        return [e for e in self.events if isinstance(e, UtteranceStarted)]


def espeak_wav(path: Path, text: str, voice: str = "en-us+f2", rate: int = 150) -> Path:
    """A sentence spoken by espeak-ng into a WAV file: what the virtual microphone plays."""
    pipeline = build_pipeline(
        "assistant-headless", [f"synthesizer.voice={voice}", f"synthesizer.rate={rate}"]
    )
    try:
        chunks, _ = synthesize_all(pipeline.synthesizer, parse_marked_text(text))
    finally:
        pipeline.close()
    write_wav(path, concat_chunks(chunks), chunks[0].sample_rate)
    return path


def fresh_espeak_wavs(folder: Path, texts: list[str], voice: str = "en-us+f2", rate: int = 150) -> list[Path]:
    """`espeak_wav` of each text (folder/s0.wav, s1.wav, ...) in a process of its own, for
    audio that does not depend on what ran before. Why: libespeak-ng keeps synthesis state in
    statics that the synthesizer's reload clears only when nothing else in the process holds
    the library (plugins/espeak/binding.py reload); in a test worker, after another test's
    synthesis with its pipeline still open, the same sentences came out otherwise, and
    Whisper made 14 errors in them instead of 10."""
    paths = [folder / f"s{i}.wav" for i in range(len(texts))]
    jobs = json.dumps([[str(path), text] for path, text in zip(paths, texts, strict=True)])
    script = (
        "import json, sys\nfrom pathlib import Path\nfrom virtual_mic import espeak_wav\n"
        f"for path, text in json.loads(sys.argv[1]):\n    espeak_wav(Path(path), text, {voice!r}, {rate})\n"
    )
    here = str(Path(__file__).resolve().parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")]))}
    subprocess.run([sys.executable, "-c", script, jobs], env=env, check=True, timeout=120)
    return paths
