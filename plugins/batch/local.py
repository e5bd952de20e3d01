"""`--engine local`: a pool of worker processes on this machine, one item at a time each.

Not concurrent.futures: its pool breaks as a whole when one worker dies, and it cannot say
which item the dead one held. Here each worker has its own pipe, the main process knows
which item each holds, and a worker that dies (killed, out of memory) is replaced and its
item handed out again, up to `retries` times.
"""

from __future__ import annotations

import logging
import multiprocessing
import shutil
import signal
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

from .plan import Task
from .work import partial_dir, run_item

log = logging.getLogger("mimika")

OnResult = Callable[[Task, dict[str, Any]], None]
STOP_SECONDS = 10.0
"""How long a stopped worker may take to clean up before it is killed."""


def worker_main(conn: Connection) -> None:
    """A worker: Ctrl-C is the main process's to handle (it stops the workers with SIGTERM,
    which ends the item cleanly: the encoder's partial file is removed)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    from mimika.pipeline.api import Terminated, terminate_cleanly

    with terminate_cleanly():
        while True:
            try:
                task = conn.recv()
                if task is None:
                    return
                conn.send(run_item(task))
            except (EOFError, BrokenPipeError, Terminated):
                return


@dataclass
class Worker:
    process: BaseProcess
    conn: Connection
    task: Task | None = None


class LocalEngine:
    name = "local"

    def __init__(self, workers: int, retries: int) -> None:
        self.workers = workers
        self.retries = retries
        self.context: Any = None
        self.pool: list[Worker] = []

    def run(self, tasks: list[Task], on_result: OnResult, on_start: Callable[[Task, str], None]) -> None:
        """Every task's result to `on_result` (in the main process) as it ends. Raises whatever
        stops it (KeyboardInterrupt, Terminated) after stopping the workers."""
        pending = deque(tasks)
        self.context = multiprocessing.get_context(start_method())
        try:
            for _ in range(min(self.workers, len(tasks))):
                self.pool.append(self._spawn())
            while pending or any(w.task for w in self.pool):
                for worker in self.pool:
                    if worker.task is None and pending:
                        task = pending.popleft()
                        if not self._give(worker, task):
                            pending.appendleft(task)
                            continue
                        on_start(task, f"pid {worker.process.pid}")
                busy = [w for w in self.pool if w.task is not None]
                ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout=1.0))
                for worker in busy:
                    if worker.conn in ready or worker.process.sentinel in ready:
                        self._collect(worker, pending, on_result)
        finally:
            self.stop()

    def _spawn(self) -> Worker:
        ours, theirs = self.context.Pipe()
        process = self.context.Process(target=worker_main, args=(theirs,), daemon=True, name="mimika-batch")
        # Ctrl-C reaches the whole terminal group: a worker starts with SIGINT blocked, so it
        # cannot die of one while it imports, and ignores it from then on.
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            process.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        theirs.close()
        return Worker(process, ours)

    def _give(self, worker: Worker, task: Task) -> bool:
        """Hand `task` to an idle worker; False (and a fresh worker in its place) when it died idle."""
        try:
            worker.conn.send(task)
        except (BrokenPipeError, ConnectionResetError, EOFError):
            self._replace(worker)
            return False
        worker.task = task
        return True

    def _collect(self, worker: Worker, pending: deque[Task], on_result: OnResult) -> None:
        task = worker.task
        assert task is not None
        try:
            if worker.conn.poll():
                result = worker.conn.recv()
                worker.task = None
                on_result(task, result)
                return
        except (EOFError, ConnectionResetError, OSError):
            pass
        if worker.process.is_alive():
            return
        worker.process.join()
        worker.task = None
        shutil.rmtree(partial_dir(task), ignore_errors=True)
        reason = describe_exit(worker.process.exitcode)
        self._replace(worker)
        if task.attempt <= self.retries:
            log.warning(
                "batch: %s: the worker %s; trying again (attempt %d)", task.id, reason, task.attempt + 1
            )
            pending.appendleft(task.retried())
            return
        on_result(
            task,
            {
                "status": "failed",
                "attempts": task.attempt,
                "error": f"the worker {reason} on attempt {task.attempt} (--retries {self.retries})",
            },
        )

    def _replace(self, worker: Worker) -> None:
        fresh = self._spawn()
        worker.conn.close()
        worker.process, worker.conn, worker.task = fresh.process, fresh.conn, None

    def stop(self) -> None:
        """Idle workers are told to leave; busy ones (stopped mid-item) get SIGTERM, which
        ends the item cleanly; any still there after STOP_SECONDS are killed."""
        for worker in self.pool:
            try:
                if worker.task is None:
                    worker.conn.send(None)
                elif worker.process.is_alive():
                    worker.process.terminate()
            except (OSError, ValueError):
                pass
        for worker in self.pool:
            worker.process.join(STOP_SECONDS)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.conn.close()
        self.pool.clear()


def start_method() -> str:
    """'fork' where the main process has no other thread (it has imported and loaded the
    plugins already, so a worker, or a dead one's replacement, starts at once); else
    'forkserver', since forking a threaded process can copy a lock that another thread held."""
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


def describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code} mid-item"
