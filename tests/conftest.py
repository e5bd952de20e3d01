"""Shared fixtures. tests/testdist is a third-party distribution (with entry-point metadata)
put on sys.path, so its stages load through the same path as any installed plugin."""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
TESTDIST = TESTS / "testdist"
ROOT = TESTS.parent

sys.path.insert(0, str(TESTDIST))
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTDIST), os.environ.get("PYTHONPATH")]))
os.environ["MIMIKA_PROFILE_PATH"] = str(TESTS / "profiles")
# Baked occlusion (plugins/gl/occlusion.py) is shared by the run's processes, not left in ~/.cache.
CACHE = tempfile.mkdtemp(prefix="mimika-test-cache-")
os.environ["MIMIKA_CACHE_DIR"] = CACHE
atexit.register(shutil.rmtree, CACHE, True)


def run_mimika(
    *args: str, cwd: Path | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """The real command line, in a subprocess, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "pipeline", *args],
        cwd=cwd,
        env={**os.environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture
def mimika():
    return run_mimika
