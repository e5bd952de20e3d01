"""One item's work, the same function whichever engine runs it (a local process or a Ray task).

`run_item` renders into a private folder under OUTDIR/.partial and renames each finished
file into OUTDIR, so a file under its final name is always whole, whether the worker
finished, failed, was stopped or was killed. A bad item (text that does not parse, a
missing file, a failed render) comes back as a failed result; only a dying process (or a
signal) leaves without one, and then the engine retries the item.

Each process keeps its pipeline warm between items: the plugin registry, and every stage
whose plugin and settings are the same as the last item's (the voice, the head model, the
audio sink). The mapper and the renderer are built fresh for each item, since they hold
the item's own state (the face track, idle-life randomness, the output file), so an item's
frames never depend on which items the worker rendered before.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mimika.pipeline.api import (
    STAGE_SECTIONS,
    BuildContext,
    ConfigError,
    MarkedText,
    MimikaError,
    Pipeline,
    Registry,
    Stage,
    TextError,
    limit,
    load_profile,
    load_registry,
    one_line,
    parse_marked_text,
    read_limited,
    run_offline,
)

from .plan import Task

PARTIAL_DIR = ".partial"
FRESH_SECTIONS = ("mapper", "renderer")
"""Stages built anew for every item: they carry the item's state."""


def partial_dir(task: Task) -> Path:
    """Where this attempt writes before its files are renamed into place."""
    return Path(task.out_dir) / PARTIAL_DIR / f"{task.id}.{task.attempt}"


@dataclass
class WarmStages:
    """The stages this process built for earlier items, reused while their settings match."""

    registry: Registry | None = None
    stages: dict[str, tuple[str, Any, Stage]] = field(default_factory=dict)

    def build(self, task: Task, overrides: list[str]) -> Pipeline:
        if self.registry is None:
            self.registry = load_registry()
        profile = load_profile(task.profile, self.registry, overrides)
        context = BuildContext(registry=self.registry, base_dir=Path(task.work_dir))
        built: dict[str, Stage] = {}
        fresh: list[Stage] = []
        try:
            for section in STAGE_SECTIONS:
                spec = profile.stages[section]
                cached = self.stages.get(section)
                if (
                    section not in FRESH_SECTIONS
                    and cached
                    and cached[0] == spec.use
                    and cached[1] == spec.config
                ):
                    built[section] = cached[2]
                    continue
                stage = spec.factory(spec.config, context)
                fresh.append(stage)
                built[section] = stage
                if section not in FRESH_SECTIONS:
                    if cached:
                        cached[2].close()
                    self.stages[section] = (spec.use, spec.config, stage)
        except BaseException:
            for stage in fresh:
                stage.close()
            self.forget()
            raise
        return Pipeline(profile, self.registry, audio=built.pop("audio"), **built)  # type: ignore[arg-type]

    def forget(self) -> None:
        """Close the kept stages: after a failure their state is not to be trusted."""
        for _, _, stage in self.stages.values():
            with contextlib.suppress(Exception):
                stage.close()
        self.stages.clear()


WARM = WarmStages()
"""This process's warm stages (a Ray worker process keeps them between tasks too)."""


def run_item(task: Task) -> dict[str, Any]:
    """Render one item; the result is what results.jsonl records (status done or failed)."""
    started = time.perf_counter()
    scratch = partial_dir(task)
    result: dict[str, Any] = {"id": task.id, "line": task.line, "attempts": task.attempt}
    try:
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
        result.update(_render(task, scratch))
        result["status"] = "done"
    except MimikaError as exc:
        result.update(status="failed", error=one_line(str(exc)))
        WARM.forget()
    except Exception as exc:  # a plugin's bug is this item's failure, not the batch's
        result.update(status="failed", error=one_line(f"{type(exc).__name__}: {exc}"))
        WARM.forget()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    result.update(
        wall=round(time.perf_counter() - started, 4),
        ended=round(time.time(), 3),
        worker=f"{socket.gethostname()}:{os.getpid()}",
        peak_rss_mb=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    )
    return result


def _render(task: Task, scratch: Path) -> dict[str, Any]:
    marked = read_item_text(task)
    overrides = task.stage_overrides()
    rendered = scratch / task.outputs[0]
    if task.render_suffix is not None:
        overrides.append(f"renderer.path={json.dumps(str(rendered))}")
    pipeline = WARM.build(task, overrides)
    try:
        result = run_offline(pipeline, marked)
        fps = float(getattr(pipeline.renderer.config, "fps", 30.0))
        if task.exports:
            export = pipeline.registry.get("exporter", "lipsync").factory
            transcript = result.transcript(marked.source, pipeline.synthesizer.alphabet)
            for name in task.outputs[1:]:
                export(transcript, pipeline.mapper.track, scratch / name, fps, pipeline.registry)
    finally:
        pipeline.mapper.close()
        pipeline.renderer.close()
    summary: dict[str, Any] = {"seconds": round(result.duration, 4), "frames": result.frames}
    stats = getattr(pipeline.renderer, "stats", None)
    if task.render_suffix is None:
        summary["digest"] = stats.digest if stats is not None else None
        (scratch / task.outputs[0]).write_text(json.dumps({"id": task.id, **summary}) + "\n")
    for name in task.outputs:
        _move_into_place(scratch / name, Path(task.out_dir) / name)
    return {**summary, "outputs": list(task.outputs)}


def read_item_text(task: Task) -> MarkedText:
    """The item's marked text: what a recording is aligned with; empty for a transcript."""
    if task.kind == "transcript" or (task.kind == "audio" and task.text is None and task.text_file is None):
        return MarkedText.plain("")  # a transcript has its events; a bare recording is recognized
    where = "text"
    source = task.text
    if task.text_file is not None:
        assert task.text_file is not None
        where = task.text_file
        raw = read_limited(Path(where), int(limit("max_text_bytes")), where, "MIMIKA_MAX_TEXT_BYTES")
        try:
            source = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{where}: not UTF-8 text (byte {exc.start})") from None
    assert source is not None
    try:
        return parse_marked_text(source)
    except TextError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _move_into_place(source: Path, target: Path) -> None:
    """One rename (atomic within OUTDIR); a folder of frames replaces the old folder."""
    if not source.exists():
        raise ConfigError(f"the renderer wrote no {source.name}")
    if source.is_dir() and target.is_dir():
        shutil.rmtree(target)
    os.replace(source, target)
