"""`--engine ray`: the same item function as Ray tasks on an existing cluster (or, with no
address, the local instance `ray.init()` starts). Ray schedules; this module only keeps a
window of tasks in flight, retries an item whose worker died, and hands each result back.

Every machine of the cluster must see OUTDIR and the manifest's files at the same paths
(a shared file system), and run the same Mimika: the workers write the outputs themselves.
"""

from __future__ import annotations

import logging
import os
import shutil
from collections import deque
from collections.abc import Callable
from typing import Any

from mimika.pipeline.api import ConfigError

from .local import OnResult
from .plan import Task
from .work import partial_dir, run_item

log = logging.getLogger("mimika")
EXTRA = "pip install 'mimika[batch]'"


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ConfigError(f"--engine ray needs Ray, which is not installed: {EXTRA}") from None
    return ray


class RayEngine:
    name = "ray"

    def __init__(self, address: str | None, workers: int | None, retries: int) -> None:
        self.address = address
        self.workers = workers
        self.retries = retries
        self.ray = import_ray()

    def connect(self) -> None:
        env = {k: v for k, v in os.environ.items() if k.startswith("MIMIKA_")}
        options: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
        if env:
            options["runtime_env"] = {"env_vars": env}
        if self.address is None:
            options["include_dashboard"] = False
        try:
            self.ray.init(address=self.address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            detail = " ".join(str(exc).split())[:300]
            raise ConfigError(
                f"--address {self.address or '(none)'}: cannot use this Ray cluster ({detail})"
            ) from None

    def run(self, tasks: list[Task], on_result: OnResult, on_start: Callable[[Task, str], None]) -> None:
        ray = self.ray
        self.connect()
        flight: dict[Any, Task] = {}
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(run_item)
            cpus = int(ray.cluster_resources().get("CPU", 1))
            window = self.workers or max(1, cpus) * 2
            pending = deque(tasks)
            while pending or flight:
                while pending and len(flight) < window:
                    task = pending.popleft()
                    flight[remote.remote(task)] = task
                    on_start(task, "a Ray task")
                done, rest = ray.wait(list(flight), num_returns=1, timeout=1.0)
                if done and rest:  # and whatever else is ready: one pass over the window per batch
                    done += ray.wait(rest, num_returns=len(rest), timeout=0)[0]
                for ref in done:
                    task = flight.pop(ref)
                    result = self._result(ref, task, pending)
                    if result is not None:
                        on_result(task, result)
        except BaseException:
            for ref in flight:
                ray.cancel(ref, force=True)
            for task in flight.values():
                shutil.rmtree(partial_dir(task), ignore_errors=True)
            raise
        finally:
            ray.shutdown()

    def _result(self, ref: Any, task: Task, pending: deque[Task]) -> dict[str, Any] | None:
        """The task's result; None when it was put back to retry after its worker died."""
        exceptions = self.ray.exceptions
        try:
            return self.ray.get(ref)
        except exceptions.RayTaskError as exc:  # run_item raised: not a dead worker
            return {
                "status": "failed",
                "attempts": task.attempt,
                "error": f"{type(exc.cause).__name__}: {exc.cause}",
            }
        except exceptions.RayError as exc:
            shutil.rmtree(partial_dir(task), ignore_errors=True)
            reason = " ".join(str(exc).split())[:200]
            if task.attempt <= self.retries:
                log.warning("batch: %s: the Ray worker died (%s); trying again", task.id, reason)
                pending.appendleft(task.retried())
                return None
            return {
                "status": "failed",
                "attempts": task.attempt,
                "error": f"the Ray worker died on attempt {task.attempt} (--retries {self.retries}): {reason}",
            }
