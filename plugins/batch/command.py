"""`mimika batch MANIFEST -o OUTDIR`: render every item of a manifest, on this machine's
cores or a Ray cluster, surviving bad items and dead workers, resuming where it stopped."""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import click

from mimika.pipeline.api import (
    ConfigError,
    Terminated,
    command_registry,
    one_line,
    signals_deferred,
    terminate_cleanly,
)

from .manifest import read_manifest
from .plan import RESULTS_NAME, Task, plan_tasks
from .progress import ItemProgress
from .results import ResultsLog, read_previous, reusable, skipped_row
from .work import PARTIAL_DIR, WARM

log = logging.getLogger("mimika")
SHOWN_FAILURES = 10


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@click.command("batch")
@click.argument("manifest", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    "out_dir",
    required=True,
    type=click.Path(path_type=Path),
    help="Folder for the outputs and results.jsonl.",
)
@click.option("--engine", type=click.Choice(["local", "ray"]), default="local", show_default=True)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    help="Processes (local; default: the core count) or tasks in flight (ray; default: 2 per cluster CPU).",
)
@click.option(
    "--retries",
    type=click.IntRange(min=0),
    default=2,
    show_default=True,
    help="Times an item whose worker died is tried again.",
)
@click.option("--address", help="Ray cluster: auto, host:port or ray://host:port (with --engine ray).")
@click.option(
    "--profile", "-p", default="default", show_default=True, help="Profile of items that name none."
)
@click.option(
    "--set",
    "overrides",
    multiple=True,
    metavar="SECTION.KEY=VALUE",
    help="Override a key for every item (an item's own `set` comes after).",
)
@click.pass_context
def batch(ctx, manifest, out_dir, engine, workers, retries, address, profile, overrides) -> None:
    """Render every item of MANIFEST (JSON Lines or CSV) into OUTDIR; see docs/batch.md."""
    quiet = bool((ctx.obj or {}).get("quiet"))
    if address is not None and engine != "ray":
        raise ConfigError("--address goes with --engine ray")
    runner = _engine(engine, workers, retries, address)
    checked = read_manifest(manifest)
    registry = command_registry()
    tasks = plan_tasks(checked, registry, out_dir, profile, overrides)
    WARM.registry = registry  # local workers forked from here start with it loaded
    _prepare_out_dir(out_dir)
    with _locked(out_dir), terminate_cleanly():
        shutil.rmtree(out_dir / PARTIAL_DIR, ignore_errors=True)
        code = run_batch(tasks, out_dir, runner, quiet)
        shutil.rmtree(out_dir / PARTIAL_DIR, ignore_errors=True)
    if code:
        sys.exit(code)  # click's non-standalone main would swallow ctx.exit's status


def _engine(engine: str, workers: int | None, retries: int, address: str | None) -> Any:
    if engine == "ray":
        from .ray_engine import RayEngine

        return RayEngine(address, workers, retries)
    from .local import LocalEngine

    return LocalEngine(workers or default_workers(), retries)


def _prepare_out_dir(out_dir: Path) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"-o {out_dir}: not a folder")
    if not out_dir.parent.is_dir():
        raise ConfigError(f"-o {out_dir}: folder {out_dir.parent} does not exist")
    try:
        out_dir.mkdir(exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"-o {out_dir}: cannot create it ({exc.strerror or exc})") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise ConfigError(f"-o {out_dir}: folder is not writable")


@contextlib.contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    """One batch at a time per OUTDIR: two would render the same items over each other."""
    with open(out_dir / ".batch.lock", "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ConfigError(f"-o {out_dir}: another mimika batch is writing there") from None
        yield


def run_batch(tasks: list[Task], out_dir: Path, engine: Any, quiet: bool) -> int:
    """Skip what an earlier run finished, run the rest, keep results.jsonl true throughout;
    the exit status: 0, 1 when an item failed, 128 + signal when stopped."""
    started = time.perf_counter()
    previous = read_previous(out_dir / RESULTS_NAME)
    skipped = [skipped_row(previous[t.id]) for t in tasks if reusable(t, previous.get(t.id))]
    skipped_ids = {row["id"] for row in skipped}
    todo = [t for t in tasks if t.id not in skipped_ids]
    results = ResultsLog(out_dir / RESULTS_NAME, skipped)
    progress = None if quiet or not todo else ItemProgress(len(todo))
    finished: dict[str, dict[str, Any]] = {}

    def on_result(task: Task, result: dict[str, Any]) -> None:
        with signals_deferred():  # a Ctrl-C here must not leave the item with no line, or two
            results.write(task, result)
            finished[task.id] = result
        if progress is not None:
            progress.update(result["status"])

    def on_start(task: Task, where: str) -> None:
        log.info("batch: %s started on %s (attempt %d)", task.id, where, task.attempt)

    stopped: BaseException | None = None
    try:
        if todo:
            engine.run(todo, on_result, on_start)
    except (KeyboardInterrupt, Terminated) as exc:
        stopped = exc
    finally:
        with signals_deferred():
            for task in todo:
                if task.id not in finished:
                    results.write(
                        task,
                        {
                            "status": "interrupted",
                            "attempts": task.attempt,
                            "error": "stopped before it finished",
                        },
                    )
            results.close()
    failed = [(t, finished[t.id]) for t in todo if finished.get(t.id, {}).get("status") == "failed"]
    done = sum(1 for r in finished.values() if r["status"] == "done")
    _summary(failed, done, len(skipped), len(todo) - len(finished), time.perf_counter() - started, out_dir)
    if isinstance(stopped, Terminated):
        return stopped.exit_code
    if stopped is not None:
        return 130
    return 1 if failed else 0


def _summary(
    failed: list[tuple[Task, dict[str, Any]]],
    done: int,
    skipped: int,
    not_run: int,
    wall: float,
    out_dir: Path,
) -> None:
    for task, result in failed[:SHOWN_FAILURES]:
        click.echo(
            f"batch: failed {task.id} (line {task.line}): {one_line(str(result.get('error')))}", err=True
        )
    if len(failed) > SHOWN_FAILURES:
        click.echo(
            f"batch: ... {len(failed) - SHOWN_FAILURES} more failures in {out_dir / RESULTS_NAME}", err=True
        )
    rate = 60.0 * (done + len(failed)) / wall if wall > 0 else 0.0
    stopped = f", {not_run} not run (stopped)" if not_run else ""
    click.echo(
        f"batch: {done} rendered, {len(failed)} failed, {skipped} skipped{stopped} in {wall:.1f} s"
        f" ({rate:.1f} clips/min) -> {out_dir / RESULTS_NAME}",
        err=True,
    )
