"""A private Xvfb for the window tests: skipped where Xvfb is missing, but never under CI."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import time
from collections.abc import Iterator

import pytest


@contextlib.contextmanager
def xvfb(screen: str = "1024x768x24", first: int = 90) -> Iterator[str]:
    """Start Xvfb on a free display number; yields its name (":N")."""
    if shutil.which("Xvfb") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("Xvfb is required in CI")
        pytest.skip("Xvfb is not installed")
    number = first + os.getpid() % 100
    while os.path.exists(f"/tmp/.X11-unix/X{number}"):
        number += 1
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", screen, "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 10
        while not os.path.exists(f"/tmp/.X11-unix/X{number}"):
            if server.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"Xvfb :{number} did not start")
            time.sleep(0.05)
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)
