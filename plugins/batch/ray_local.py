"""A throwaway Ray head on this machine, for the tests and tools/bench_batch.py: `ray start
--head` on loopback with a fresh auth token, stopped by pid (its session's processes) at the
end, never by `ray stop`, which would stop every Ray of the user."""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class LocalCluster:
    address: str
    env: dict[str, str]
    """The environment that reaches it (RAY_AUTH_TOKEN set)."""
    session: int
    """The session id of `ray start`, which every process of the cluster shares."""


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@contextlib.contextmanager
def local_cluster(cpus: int = 2, start_seconds: float = 120.0) -> Iterator[LocalCluster]:
    """A head node with `cpus` CPUs until the block ends."""
    temp = tempfile.mkdtemp(prefix="mray")  # short: Ray's socket paths must fit in 107 bytes
    port = free_port()
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(16)}
    ray = Path(sys.executable).with_name("ray")
    command = [str(ray), "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}"]
    command += [
        f"--num-cpus={cpus}",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={temp}",
    ]
    head = subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        seen: list[str] = []
        deadline = time.monotonic() + start_seconds
        assert head.stdout is not None
        for line in head.stdout:
            seen.append(line)
            if "Ray runtime started" in line:
                break
            if time.monotonic() > deadline:
                break
        else:
            raise RuntimeError("ray start failed:\n" + "".join(seen[-20:]))
        if "Ray runtime started" not in seen[-1]:
            raise RuntimeError("ray start did not start in time:\n" + "".join(seen[-20:]))
        yield LocalCluster(f"127.0.0.1:{port}", env, head.pid)
    finally:
        stop(head)
        shutil.rmtree(temp, ignore_errors=True)


def stop(head: subprocess.Popen) -> None:
    """SIGTERM to the head's process group, then SIGKILL to every process of its session
    (the workers have process groups of their own) still there after 2 s (a head drains for 30 s otherwise)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(head.pid, signal.SIGTERM)
    deadline = time.monotonic() + 2
    while time.monotonic() < deadline and session_pids(head.pid):
        head.poll()
        time.sleep(0.1)
    for pid in session_pids(head.pid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    head.wait(timeout=30)


def session_pids(session: int) -> list[int]:
    """Live processes of the session (zombies are already dead)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if os.getsid(int(entry.name)) == session and ") Z " not in (entry / "stat").read_text():
                    found.append(int(entry.name))
            except (OSError, ProcessLookupError):
                continue
    return found


def task_pids(session: int, name: str = "run_item") -> list[int]:
    """The cluster's workers running task `name` now (Ray titles them ray::NAME)."""
    found = []
    for pid in session_pids(session):
        with contextlib.suppress(OSError):
            if Path(f"/proc/{pid}/cmdline").read_bytes().startswith(f"ray::{name}".encode()):
                found.append(pid)
    return found
