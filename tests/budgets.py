"""Named time budgets: pyproject.toml gives every test 30 s (pytest-timeout); the tests that
wait on a browser, a microphone, a neural model, a render or a build get longer ones here, about four times
what they take on a quiet 2-core machine, so that two CPU hogs beside the suite do not fail
them and a hang still ends with the stack of every thread.

A module takes one as `pytestmark = budgets.BROWSER`. Each also marks its tests `slow`, so
`make test-quick` (-m "not slow") leaves them out."""

from __future__ import annotations

import pytest

BROWSER = [pytest.mark.timeout(180), pytest.mark.slow]
"""Chromium or Firefox driving the page: start, model download, WebGL on a software rasterizer."""

FIREFOX = [pytest.mark.timeout(400), pytest.mark.slow]
"""Firefox, whose first sound can hold its page for minutes on a saturated machine: a start
given up after a minute for another (tests/web_firefox.py FIRST_SOUND_SECONDS, STARTS)."""

MICROPHONE = [pytest.mark.timeout(180), pytest.mark.slow]
"""Speech played into a virtual microphone and recognized, or spoken at a terminal."""

NEURAL = [pytest.mark.timeout(150), pytest.mark.slow]
"""A score of sentences through a neural model on the CPU: Piper speaking, Whisper hearing."""

RENDER = [pytest.mark.timeout(150), pytest.mark.slow]
"""Whole videos, fitted heads and batches of them."""

BUILD = [pytest.mark.timeout(400), pytest.mark.slow]
"""A wheel built and installed into a new venv, mypy over the tree, a fuzz run."""
