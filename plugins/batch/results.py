"""OUTDIR/results.jsonl: one line per item, written as each item ends, so it is true at any
moment (after Ctrl-C, a crash, or a kill) and a rerun can tell what is already done."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, TextIO

from mimika.pipeline.api import atomic_output

from .plan import Task

FINISHED = ("done", "skipped")
"""Statuses whose outputs a rerun may keep."""


def read_previous(path: Path) -> dict[str, dict[str, Any]]:
    """The last line for each id of an earlier run's results (unreadable lines are ignored:
    the item is then simply rendered again)."""
    found: dict[str, dict[str, Any]] = {}
    try:
        with open(path, encoding="utf-8") as src:
            for line in src:
                try:
                    row = json.loads(line)
                except ValueError:
                    continue
                if isinstance(row, dict) and isinstance(row.get("id"), str):
                    found[row["id"]] = row
    except (OSError, UnicodeDecodeError):
        return {}
    return found


def reusable(task: Task, previous: dict[str, Any] | None) -> bool:
    """The earlier run finished this item from the same inputs, and its files are all there."""
    if previous is None or previous.get("status") not in FINISHED:
        return False
    if previous.get("hash") != task.input_hash or previous.get("outputs") != list(task.outputs):
        return False
    return all((Path(task.out_dir) / name).exists() for name in task.outputs)


class ResultsLog:
    """Starts results.jsonl afresh with the skipped items' lines (replaced atomically), then
    appends each item's line as it ends, flushed, so a crash loses no finished item."""

    def __init__(self, path: Path, skipped: list[dict[str, Any]]) -> None:
        self.path = path
        with atomic_output(path) as tmp:
            tmp.write_text("".join(_line(row) for row in skipped), encoding="utf-8")
        self._out: TextIO = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed by close())

    def write(self, task: Task, result: dict[str, Any]) -> None:
        row = {"id": task.id, "line": task.line, **result, "hash": task.input_hash}
        self._out.write(_line(row))
        self._out.flush()

    def close(self) -> None:
        if not self._out.closed:
            self._out.flush()
            os.fsync(self._out.fileno())
            self._out.close()


def skipped_row(previous: dict[str, Any]) -> dict[str, Any]:
    """An earlier line carried over: same outputs, digest and timings, status 'skipped'."""
    return {**previous, "status": "skipped", "error": None}


def _line(row: dict[str, Any]) -> str:
    return json.dumps(row, ensure_ascii=False) + "\n"
