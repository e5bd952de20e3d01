"""`mimika chat` as users run it: at a terminal (a real pty) with the rules responder, and
with piped input; the face speaks into a WAV sink (assistant-headless), which is checked."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

import budgets
import numpy as np
from conftest import ROOT

from mimika.pipeline.audio import read_wav

pytestmark = budgets.MICROPHONE

ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]|\r")


class Terminal:
    """A child process on a pseudo-terminal: what a user at a terminal sees and types."""

    def __init__(self, args: list[str]) -> None:
        master, slave = pty.openpty()

        def controlling_terminal() -> None:  # as a login shell's child has: Ctrl-C becomes SIGINT
            os.setsid()
            fcntl.ioctl(0, termios.TIOCSCTTY, 0)

        self.process = subprocess.Popen(
            args,
            stdin=slave,
            stdout=slave,
            stderr=slave,
            cwd=ROOT,
            close_fds=True,
            preexec_fn=controlling_terminal,
        )
        os.close(slave)
        self.master = master
        self.screen = ""

    def read_until(self, pattern: str, timeout: float = 30.0) -> str:
        deadline = time.monotonic() + timeout
        while not re.search(pattern, self.text()):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"never saw {pattern!r}; the screen:\n{self.text()}")
            ready, _, _ = select.select([self.master], [], [], remaining)
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except OSError:  # the child closed the terminal
                    data = b""
                if not data:
                    raise AssertionError(f"ended before {pattern!r}; the screen:\n{self.text()}")
                self.screen += data.decode("utf-8", errors="replace")
        return self.text()

    def type(self, text: str) -> None:
        os.write(self.master, text.encode())

    def text(self) -> str:
        return ANSI.sub("", self.screen)

    def finish(self, timeout: float = 30.0) -> int:
        deadline = time.monotonic() + timeout
        while self.process.poll() is None and time.monotonic() < deadline:
            ready, _, _ = select.select([self.master], [], [], 0.1)
            if ready:
                try:
                    self.screen += os.read(self.master, 4096).decode("utf-8", errors="replace")
                except OSError:
                    break
        code = self.process.wait(timeout=max(0.1, deadline - time.monotonic()))
        os.close(self.master)
        return code


def _chat(*args: str) -> list[str]:
    return [sys.executable, "-m", "mimika.pipeline", "chat", "-p", "assistant-headless", *args]


def test_chat_at_a_terminal_with_rules_and_barge_in(tmp_path):
    wav = tmp_path / "chat.wav"
    term = Terminal(_chat("-r", "rules", "--set", "audio.use=wav", "--set", f"audio.path={wav}"))
    term.read_until(r"you> $")
    term.type("Hello, Mimika!\n")
    screen = term.read_until(r"mimika> What shall we talk about\?\nyou> ")
    captions = re.findall(r"mimika> (.*)", screen)
    assert captions == ["Hello!", "Nice to see you.", "What shall we talk about?"]  # sentence by sentence

    term.type("tell me a joke\n")
    term.read_until(r"mimika> Why did the spline cross the road\?")
    term.type("how are you?\n")  # barge in: the rest of the joke is dropped
    term.read_until(r"mimika> My surfaces are smooth today\.")
    term.type("\x04")  # Ctrl-D: end of input, once the reply has been heard
    code = term.finish()
    screen = term.text()
    assert code == 0, screen
    assert "To reach the next control point" not in screen
    assert "Traceback" not in screen and "error" not in screen

    samples, rate = read_wav(wav)
    assert rate == 22050
    # three greetings, half a joke and an answer: several seconds of speech, not silence
    assert len(samples) / rate > 5.0
    assert float(np.sqrt(np.mean(samples**2))) > 0.02


def test_ctrl_c_at_the_terminal_stops_speaking_and_quits():
    term = Terminal(_chat("-r", "rules"))
    term.read_until(r"you> $")
    term.type("tell me a joke\n")
    term.read_until(r"mimika> Why did the spline cross the road\?")
    term.type("\x03")
    started = time.monotonic()
    code = term.finish(timeout=10)
    assert code == 0, term.text()
    assert time.monotonic() - started < 5  # at once, not after the joke
    assert "To reach the next control point" not in term.text() and "Traceback" not in term.text()


def test_piped_lines_are_spoken_in_order_to_the_end(tmp_path):
    wav = tmp_path / "piped.wav"
    lines = "First line. It has two sentences.\n\nSecond line!\n"
    result = subprocess.run(
        _chat("--set", "audio.use=wav", "--set", f"audio.path={wav}"),
        input=lines,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "mimika> First line.",
        "mimika> It has two sentences.",
        "mimika> Second line!",
    ]
    samples, rate = read_wav(wav)
    seconds = len(samples) / rate
    assert 2.5 < seconds < 10, seconds  # all of it was heard, none of it twice


def test_piped_lines_are_spoken_as_they_arrive():
    chat = subprocess.Popen(
        _chat(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT
    )
    assert chat.stdin is not None and chat.stdout is not None
    watchdog = threading.Timer(30, chat.kill)  # a chat that waited for EOF would block readline
    watchdog.start()
    chat.stdin.write("The first line arrives.\n")
    chat.stdin.flush()
    assert chat.stdout.readline() == "mimika> The first line arrives.\n"  # spoken before the next comes
    chat.stdin.write("Then the second.\n")
    chat.stdin.close()
    assert chat.stdout.readline() == "mimika> Then the second.\n"
    assert chat.wait(timeout=30) == 0, chat.stderr.read()
    watchdog.cancel()


def test_command_responder_failure_is_one_line_and_chat_goes_on(tmp_path):
    bot = tmp_path / "bot.py"
    bot.write_text(
        "import sys\nline = sys.stdin.readline().strip()\n"
        "if line == 'fail':\n    sys.stderr.write('no model\\n'); sys.exit(4)\n"
        "print('You said ' + line + '.')\n"
    )
    result = subprocess.run(
        _chat("--command", f"{sys.executable} {bot}", "--timeout", "10"),
        input="fail\nagain\n",
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == ["mimika> You said again."]
    assert result.stderr.splitlines() == [
        f"mimika: error: responder command: '{Path(sys.executable).name}' exited with status 4: no model"
    ]


def test_chat_option_mistakes_are_one_line(tmp_path):
    result = subprocess.run(
        _chat("-r", "rules", "--rules", str(tmp_path / "none.yaml")), capture_output=True, text=True, cwd=ROOT
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"mimika: error: {tmp_path / 'none.yaml'}: rules file not found"
    ]
    result = subprocess.run(_chat("-r", "rulez"), capture_output=True, text=True, cwd=ROOT, input="")
    assert result.returncode == 2
    assert "unknown responder 'rulez' (did you mean 'rules'?)" in result.stderr


def test_no_display_is_one_line_and_no_traceback():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mimika.pipeline",
            "chat",
            "--set",
            "audio.use=null",
        ],  # profile assistant: a window
        input="hi\n",
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=60,
    )
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "cannot open a window" in errors[0] and "renderer.use: null" in errors[0]


def test_the_profile_chooses_the_responder_and_the_command_line_wins(tmp_path):
    profile = tmp_path / "helper.yaml"
    profile.write_text("extends: assistant-headless\nresponder: {use: rules}\n")
    ask = {"input": "hello\n", "capture_output": True, "text": True, "cwd": ROOT, "timeout": 60}
    by_profile = subprocess.run(_chat("-p", str(profile)), **ask)
    assert by_profile.returncode == 0, by_profile.stderr
    assert by_profile.stdout.splitlines()[0] == "mimika> Hello!"  # the demo rules' greeting, not an echo
    by_option = subprocess.run(_chat("-p", str(profile), "-r", "echo"), **ask)
    assert by_option.stdout.splitlines() == ["mimika> hello"]
    by_set = subprocess.run(_chat("--set", "responder.use=rules"), **ask)
    assert by_set.stdout.splitlines()[0] == "mimika> Hello!"

    profile.write_text("extends: assistant-headless\nresponder: {use: rules, pth: mine.yaml}\n")
    mistake = subprocess.run(_chat("-p", str(profile)), **ask)
    assert mistake.returncode == 2
    assert mistake.stderr.strip().splitlines() == [
        f"mimika: error: {profile}: responder.pth: unknown key (did you mean 'path'?)"
    ]
