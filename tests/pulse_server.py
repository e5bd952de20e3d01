"""A private PulseAudio server with a null sink, for tests that play real audio.

PortAudio reaches it through ALSA's pulse plugin (libasound2-plugins); `parec` records
the sink's monitor, so a test can compare what was heard with what was synthesized.
Where PulseAudio is not installed the tests skip, except under CI=true, where they fail.
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

SINK = "mimika_null"
RATE = 22050
_ENV_KEYS = ("XDG_RUNTIME_DIR", "PULSE_RUNTIME_PATH", "PULSE_SERVER", "PULSE_STATE_PATH", "PULSE_COOKIE")


def require_pulse() -> None:
    """Skip (or fail under CI) where the audio server or the PortAudio binding is missing."""
    missing = [tool for tool in ("pulseaudio", "pactl", "parec") if shutil.which(tool) is None]
    why = f"missing {', '.join(missing)}" if missing else None
    if why is None:
        try:
            import sounddevice  # noqa: F401
        except OSError as exc:
            why = f"PortAudio is not available ({exc})"
    plugin_conf = ("/usr/share/alsa/alsa.conf.d/50-pulseaudio.conf", "/etc/alsa/conf.d/50-pulseaudio.conf")
    if why is None and not any(Path(p).exists() for p in plugin_conf):
        why = "ALSA's pulse plugin (libasound2-plugins) is not installed"
    if why is not None:
        missing(f"audio tests need PulseAudio: {why} (run tools/system_deps.sh)")


class PulseServer:
    """`pulseaudio --daemonize=no` in a subprocess, in its own runtime directory."""

    def __init__(self, rate: int = RATE) -> None:
        self.rate = rate
        self.root = Path(tempfile.mkdtemp(prefix="mimika-pa-"))
        self.process: subprocess.Popen | None = None
        self._saved: dict[str, str | None] = {}

    @property
    def env(self) -> dict[str, str]:
        return {
            "XDG_RUNTIME_DIR": str(self.root),
            "PULSE_RUNTIME_PATH": str(self.root / "pulse"),
            "PULSE_STATE_PATH": str(self.root / "state"),
            "PULSE_COOKIE": str(self.root / "cookie"),
            "PULSE_SERVER": f"unix:{self.root / 'pulse' / 'native'}",
        }

    def start(self) -> PulseServer:
        (self.root / "pulse").mkdir(exist_ok=True)
        env = {**os.environ, **self.env, "HOME": str(self.root)}
        sink = f"module-null-sink sink_name={SINK} rate={self.rate} channels=1"
        command = [
            "pulseaudio", "--daemonize=no", "--exit-idle-time=-1", "-n", "--disallow-exit",
            "--use-pid-file=no", "--log-target=stderr", "--log-level=error",
            f"--load={sink}", "--load=module-native-protocol-unix auth-anonymous=1",
        ]  # fmt: skip
        self.process = subprocess.Popen(
            command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
        )
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                stderr = self.process.stderr.read().decode(errors="replace")
                raise RuntimeError(f"pulseaudio exited: {stderr}")
            pactl = ["pactl", "list", "short", "sinks"]
            probe = subprocess.run(pactl, env=env, capture_output=True, text=True)
            if probe.returncode == 0 and SINK in probe.stdout:
                break
            time.sleep(0.05)
        else:
            self.stop()
            raise RuntimeError("pulseaudio did not come up within 10 s")
        for key, value in self.env.items():
            self._saved.setdefault(key, os.environ.get(key))
            os.environ[key] = value
        return self

    def kill(self) -> None:
        """Die as a lost device would: no goodbye to the clients."""
        if self.process is not None and self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(5)

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.kill()
        if self.process is not None and self.process.stderr is not None:
            self.process.stderr.close()
        self.process = None
        for key, value in self._saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        self._saved.clear()
        shutil.rmtree(self.root, ignore_errors=True)

    def record(self) -> Recorder:
        return Recorder(self)


class Recorder:
    """parec of the null sink's monitor, float32 mono at the server's rate, read in a thread."""

    def __init__(self, server: PulseServer) -> None:
        command = [
            "parec", "-d", f"{SINK}.monitor", f"--rate={server.rate}", "--channels=1",
            "--format=float32le", "--latency-msec=10", "--raw",
        ]  # fmt: skip
        self.process = subprocess.Popen(command, env={**os.environ, **server.env}, stdout=subprocess.PIPE)
        self._chunks: list[bytes] = []
        self._total = 0
        self.arrivals: list[tuple[float, int]] = []
        """(monotonic time, bytes read so far) after each read: when the monitor's samples came."""
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        while True:
            data = self.process.stdout.read1(65536)
            if not data:
                return
            self._chunks.append(data)
            self._total += len(data)
            self.arrivals.append((time.monotonic(), self._total))

    def bytes_so_far(self) -> int:
        return self._total

    def wait_started(self, timeout: float = 5.0) -> None:
        deadline = time.monotonic() + timeout
        while self.bytes_so_far() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)

    def stop(self) -> np.ndarray:
        self.process.terminate()
        self.process.wait(5)
        self._thread.join(5)
        raw = b"".join(self._chunks)
        return np.frombuffer(raw[: len(raw) // 4 * 4], dtype="<f4").astype(np.float32)


def align(recorded: np.ndarray, reference: np.ndarray) -> tuple[int, float]:
    """Where `reference` starts in `recorded`, and their normalised cross-correlation there."""
    n = 1 << int(np.ceil(np.log2(len(recorded) + len(reference))))
    spectrum = np.fft.rfft(recorded, n) * np.conj(np.fft.rfft(reference, n))
    lag = int(np.argmax(np.fft.irfft(spectrum, n)[: max(1, len(recorded) - len(reference) + 1)]))
    segment = recorded[lag : lag + len(reference)]
    if len(segment) < len(reference):
        return lag, 0.0
    denominator = float(np.linalg.norm(segment) * np.linalg.norm(reference)) or 1.0
    return lag, float(np.dot(segment, reference) / denominator)


@pytest.fixture(scope="module")
def pulse():
    require_pulse()
    server = PulseServer().start()
    try:
        yield server
    finally:
        server.stop()


def chirp(seconds: float, seed: int = 1, rate: int = RATE) -> np.ndarray:
    """A signal with no period, so any gap or shift shows in the correlation."""
    rng = np.random.default_rng(seed)
    freq = np.convolve(rng.uniform(150, 1500, int(seconds * rate)), np.ones(200) / 200, mode="same")
    return (0.3 * np.sin(2 * np.pi * np.cumsum(freq) / rate)).astype(np.float32)


def lose_server_mid_utterance(sink) -> tuple[BaseException | None, object]:
    """Speak into `sink` through a live driver on a private server of its own, kill the
    server once the utterance is heard; return what the handle's wait() raised and the
    driver, closed."""
    from mimika_testplugin import OpenMapper, ToneSynthesizer, TriangleAnimator

    from mimika.pipeline.live import LiveConfig, LiveDriver

    require_pulse()
    server = PulseServer().start()
    driver = LiveDriver(ToneSynthesizer(), OpenMapper(), TriangleAnimator(), None, sink, LiveConfig(fps=50))
    raised: BaseException | None = None
    try:
        driver.start()
        handle = driver.say("a long sentence that the lost server will never finish saying")
        deadline = time.monotonic() + 10
        while handle.state != "speaking" and time.monotonic() < deadline:
            time.sleep(0.01)
        server.kill()
        try:
            handle.wait(10)
        except BaseException as exc:  # what the test expects to see
            raised = exc
    finally:
        driver.close()
        server.stop()
    return raised, driver


def watch_clock(sink, reads: int = 40) -> tuple[list[float], float]:
    """Read an open sink's clock every 25 ms: the readings, and its rate against the wall."""
    first_wall, first_media = time.monotonic(), sink.clock.now()
    readings = []
    for _ in range(reads):
        time.sleep(0.025)
        readings.append(sink.clock.now())
    return readings, (sink.clock.now() - first_media) / (time.monotonic() - first_wall)


def assert_block_log_whole(path: Path, played: int, rate: int = RATE) -> None:
    """A sink's block log covers what was played, block after block, in time order."""
    import json

    header, *blocks = [json.loads(line) for line in path.read_text().splitlines()]
    assert header == {"kind": "blocks", "sample_rate": rate}
    assert sum(b["frames"] for b in blocks) > played, "the log holds less than was played"
    pairs = list(itertools.pairwise(blocks))
    assert all(b["sample"] + b["frames"] == nxt["sample"] for b, nxt in pairs), "a block was dropped"
    assert all(b["dac"] < nxt["dac"] for b, nxt in pairs), "DAC times go backwards"


def play(sink, signal: np.ndarray, chunk: int = 441, rate: int = RATE) -> int:
    """Write `signal` as one utterance where the sink says the next may start; its start."""
    from mimika.pipeline.events import AudioChunk

    start = sink.next_free_sample()
    sink.hold(start)
    for begin in range(0, len(signal), chunk):
        sink.write(AudioChunk(signal[begin : begin + chunk], start + begin, rate))
    sink.release()
    return start
