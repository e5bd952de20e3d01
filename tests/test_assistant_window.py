"""`mimika chat` on the `assistant` profile itself: a real window (under an Xvfb of the
test's own) and real sound (the profile's pulse sink into a private PulseAudio null sink, recorded
from its monitor). Skips where Xvfb or PulseAudio is missing, fails under CI."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import time

import budgets
import numpy as np
import pytest
from conftest import ROOT
from pulse_server import PulseServer, require_pulse
from xvfb_server import xvfb

pytestmark = budgets.RENDER


@pytest.fixture
def display():
    with xvfb("800x700x24") as name:
        yield name


def test_chat_speaks_in_a_window_with_sound(display, tmp_path):
    require_pulse()
    pulse = PulseServer().start()
    try:
        recorder = pulse.record()
        recorder.wait_started()
        chat = subprocess.Popen(
            [sys.executable, "-m", "mimika.pipeline", "chat", "-p", "assistant", "-r", "rules"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            env={**os.environ, **pulse.env, "DISPLAY": display},
        )
        try:
            assert chat.stdin is not None
            chat.stdin.write("hello\n")
            chat.stdin.flush()
            faces = _watch_for_a_moving_face(chat, display, timeout=120)
            chat.stdin.close()
            chat.wait(timeout=60)
        finally:
            if chat.poll() is None:
                chat.kill()
        out, err = chat.stdout.read(), chat.stderr.read()
        heard = recorder.stop()
    finally:
        pulse.stop()
    assert chat.returncode == 0, err
    assert out.splitlines() == [
        "mimika> Hello!",
        "mimika> Nice to see you.",
        "mimika> What shall we talk about?",
    ]

    # the reply was heard: a few seconds of speech on the sink's monitor
    loud = np.abs(heard) > 0.05
    assert loud.sum() / pulse.rate > 0.5, float(np.abs(heard).max(initial=0))

    # the window showed the face (skin-coloured pixels), and it moved while speaking
    assert len(faces) >= 3 and _largest_change(faces) > 40, len(faces)


def _watch_for_a_moving_face(chat: subprocess.Popen, display: str, timeout: float) -> list[np.ndarray]:
    """Screenshots that show the face, taken until the mouth has been seen to move.

    Waits for that condition, not for a fixed time: on a busy machine the window can take
    many seconds to appear."""
    from PIL import ImageGrab

    faces: list[np.ndarray] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and chat.poll() is None:
        shot = np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB"))
        if _skin_fraction(shot) > 0.05:
            faces.append(shot)
            if len(faces) >= 3 and _largest_change(faces) > 40:
                break
        time.sleep(0.15)
    return faces


def _largest_change(faces: list[np.ndarray]) -> int:
    return max(int(np.abs(a.astype(int) - b.astype(int)).max()) for a, b in itertools.pairwise(faces))


def _skin_fraction(rgb: np.ndarray) -> float:
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return float(np.mean((r > 150) & (r > g + 15) & (g > b + 5)))
