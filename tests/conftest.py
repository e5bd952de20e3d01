"""Shared fixtures. tests/testdist is a third-party distribution (with entry-point metadata)
put on sys.path, so its stages load through the same path as any installed plugin."""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
TESTDIST = TESTS / "testdist"
ROOT = TESTS.parent

# A suite started in the background from a script (`make test &`) inherits SIGINT ignored, and
# an ignored signal stays ignored in every process started from it. The tests press Ctrl-C on
# the live driver and on `mimika` processes as a user's terminal does, so this run handles
# SIGINT as an interactive one would; the pytest-xdist workers, started later, inherit that.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

sys.path.insert(0, str(TESTDIST))
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTDIST), os.environ.get("PYTHONPATH")]))
os.environ["MIMIKA_PROFILE_PATH"] = str(TESTS / "profiles")
# Baked occlusion (plugins/gl/occlusion.py) is shared by the run's processes, pytest-xdist's
# workers among them, and not left in ~/.cache: the first process makes the folder and removes it.
CACHE = os.environ.get("MIMIKA_TEST_CACHE") or tempfile.mkdtemp(prefix="mimika-test-cache-")
if "MIMIKA_TEST_CACHE" not in os.environ:
    os.environ["MIMIKA_TEST_CACHE"] = CACHE
    atexit.register(shutil.rmtree, CACHE, True)
os.environ["MIMIKA_CACHE_DIR"] = CACHE


def run_mimika(
    *args: str, cwd: Path | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """The real command line, in a subprocess, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "mimika.pipeline", *args],
        cwd=cwd,
        env={**os.environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture
def mimika():
    return run_mimika
