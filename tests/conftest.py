"""Shared fixtures. tests/testdist is a third-party distribution (with entry-point metadata)
put on sys.path, so its stages load through the same path as any installed plugin."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
TESTDIST = TESTS / "testdist"
ROOT = TESTS.parent

sys.path.insert(0, str(TESTDIST))
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTDIST), os.environ.get("PYTHONPATH")]))
os.environ["MIMIKA_PROFILE_PATH"] = str(TESTS / "profiles")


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
