"""A render killed by SIGTERM, SIGHUP or Ctrl-C removes its hidden .part file and exits as a
shell expects of a process ended by that signal: 128 + its number (143, 129, 130)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

WORDS = 1200
"""Tone words of 0.25 s: five minutes of speech, far longer than the wait for the .part file."""


def part_files(folder: Path) -> list[Path]:
    return sorted(folder.glob(".out.*.part.mp4"))


def start_render(folder: Path) -> subprocess.Popen:
    def default_signals() -> None:  # an ignored signal is inherited (nohup, `&` in a script)
        for signo in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
            signal.signal(signo, signal.SIG_DFL)

    text = " ".join(["word"] * WORDS)
    return subprocess.Popen(
        [sys.executable, "-m", "mimika.pipeline", "render", text, "--profile", "tone", "-o", "out.mp4",
         "--set", "renderer.use=video", "--set", "renderer.size=[64,64]"],
        cwd=folder,
        env=os.environ.copy(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_signals,
    )  # fmt: skip


def wait_for_part_file(process: subprocess.Popen, folder: Path, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not part_files(folder):
        if process.poll() is not None:
            pytest.fail(f"render ended before its .part file appeared: {process.communicate()[1]}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail("no .part file appeared")
        time.sleep(0.005)


@pytest.mark.parametrize(
    ("signo", "code", "message"),
    [
        (signal.SIGTERM, 143, {"mimika: terminated by SIGTERM"}),
        (signal.SIGHUP, 129, {"mimika: terminated by SIGHUP"}),
        (signal.SIGINT, 130, {"mimika: interrupted", "mimika: error: interrupted; no output was written"}),
    ],
)
def test_a_signal_during_a_render_removes_the_part_file(tmp_path, signo, code, message):
    process = start_render(tmp_path)
    wait_for_part_file(process, tmp_path)
    process.send_signal(signo)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] in message  # Ctrl-C: in the frame loop, or before it
    assert part_files(tmp_path) == [] and not (tmp_path / "out.mp4").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_an_ignored_hangup_stays_ignored(tmp_path):
    """Under nohup (SIGHUP ignored) a hang-up must not stop the render."""
    result = subprocess.run(
        [sys.executable, "-c",
         "import os, signal, sys; signal.signal(signal.SIGHUP, signal.SIG_IGN);"
         "from mimika.pipeline.signals import terminate_cleanly\n"
         "with terminate_cleanly():\n"
         "    os.kill(os.getpid(), signal.SIGHUP)\n"
         "print('survived', signal.getsignal(signal.SIGHUP) is signal.SIG_IGN)"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "survived True"


def test_a_signal_inside_a_held_library_is_raised_once_its_code_returned(tmp_path):
    """As moderngl's C half calls its Python half: the Terminated comes after the call."""
    (tmp_path / "held_lib.py").write_text(
        "import os, signal, time\n"
        "def busy():\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    end = time.monotonic() + 0.2\n"
        "    while time.monotonic() < end:\n"
        "        pass\n"
        "    return 'returned'\n"
    )
    script = (
        "import sys, held_lib\n"
        "from mimika.pipeline.signals import Terminated, hold_signals_in, terminate_cleanly\n"
        "hold_signals_in(held_lib)\n"
        "result = None\n"
        "try:\n"
        "    with terminate_cleanly():\n"
        "        result = held_lib.busy()\n"
        "        import time; time.sleep(5)\n"
        "except Terminated:\n"
        "    print('terminated after', result)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60,
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])},
    )  # fmt: skip
    assert done.stdout.strip() == "terminated after returned", done.stderr
