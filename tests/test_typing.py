"""mypy, with the pydantic plugin and pyproject.toml's [tool.mypy], finds no errors.

Run as a test so that CI, which runs the suite, checks the types too: the stages are generic
over their Config, and a plugin that reads an option its Config lacks fails here first.
Without mypy installed the test is skipped, except under CI, where a missing mypy is an error.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import budgets
from ci import missing

pytestmark = budgets.BUILD

ROOT = Path(__file__).resolve().parent.parent


def test_mypy_is_clean() -> None:
    if importlib.util.find_spec("mypy") is None:
        missing("mypy is not installed (pip install -e '.[dev]')")
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "typecheck.py")],  # options from pyproject.toml
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
