"""CPU hogs beside a test or a benchmark (tools/bench_web.py imports it too): processes that
spin on a core each, killed on leaving and ending by themselves after `seconds` should that
be missed."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator

HOG = "import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n"


@contextlib.contextmanager
def cpu_hogs(count: int = 2, seconds: float = 600) -> Iterator[None]:
    started = [subprocess.Popen([sys.executable, "-c", HOG.format(seconds=seconds)]) for _ in range(count)]
    try:
        yield
    finally:
        for hog in started:
            hog.kill()
            hog.wait(10)
