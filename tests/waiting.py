"""Waiting on a condition, for test helpers that tools/ import too (so not in conftest,
which sets the test run's environment)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def wait_until(
    condition: Callable[[], Any],
    timeout: float,
    what: str,
    state: Callable[[], str] | None = None,
    period: float = 0.05,
) -> Any:
    """Poll until `condition()` is truthy and return it; else fail, naming `what` and, where
    given, the `state()` that explains it (a page's state and console)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(period)
    raise AssertionError(
        f"timed out after {timeout:g} s waiting for {what}" + (f": {state()}" if state else "")
    )
