"""mimika batch --engine ray on a real Ray cluster that the test starts on this machine
(`ray start --head`, token-protected, stopped by its process group at the end): the same
manifest gives the same outputs as the local engine, and a Ray worker killed mid-item has
its item retried."""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import av
import pytest
from conftest import TESTS, run_mimika
from test_batch import LONG, NULL, leftovers, results, start_batch, started_pid, wait_for

pytestmark = pytest.mark.slow

try:
    import ray  # noqa: F401
except ImportError:
    if os.environ.get("CI") == "true":
        raise
    pytest.skip("Ray is not installed (pip install 'mimika[ray]')", allow_module_level=True)

RAY = Path(sys.executable).with_name("ray")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """A head node with 2 CPUs; its address and the environment that reaches it."""
    temp = tempfile.mkdtemp(prefix="mray")  # short: Ray's socket paths must fit in 107 bytes
    port = free_port()
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(16)}
    command = [str(RAY), "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}"]
    command += ["--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"]
    head = subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        seen = []
        for line in head.stdout:
            seen.append(line)
            if "Ray runtime started" in line:
                break
        else:
            pytest.fail("ray start failed:\n" + "".join(seen[-20:]))
        yield {"address": f"127.0.0.1:{port}", "env": env, "group": head.pid}
    finally:
        stop_group(head)
        shutil.rmtree(temp, ignore_errors=True)


def stop_group(head: subprocess.Popen) -> None:
    """SIGTERM to the cluster's process group, then SIGKILL to every process of its session
    (the workers have groups of their own) that is left after 5 s."""
    try:
        os.killpg(head.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and session_pids(head.pid):
        head.poll()
        time.sleep(0.1)
    for pid in session_pids(head.pid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    head.wait(timeout=30)


def session_pids(session: int) -> list[int]:
    """Live processes of the session (zombies excluded: they are already dead)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if os.getsid(int(entry.name)) == session and " Z " not in (entry / "stat").read_text():
                    found.append(int(entry.name))
            except (OSError, ProcessLookupError):
                continue
    return found


def manifest(folder: Path) -> Path:
    rows = [
        {"id": "plain", "text": "Hello there, this is the first clip."},
        {"id": "joy", "text": "[joy] What a lovely day! [neutral] Back to work."},
        {"id": "sad", "text": "[sadness 70%] It rained all week."},
        {"id": "replayed", "transcript": str(TESTS / "data" / "interop" / "hello.json")},
        {"id": "exported", "text": "Export the lip sync too.", "export": ["tsv", "csv"]},
        {"id": "bad", "text": "Oops [jy] here."},
        {"id": "video-a", "text": "A short video.", "set": ["renderer.use=video", "renderer.size=[64,64]"]},
        {
            "id": "video-b",
            "text": "[surprise] And another!",
            "set": ["renderer.use=video", "renderer.size=[64,64]"],
        },
    ]
    path = folder / "manifest.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def video_durations(path: Path) -> dict[str, float]:
    with av.open(str(path)) as container:
        return {s.type: round(float(s.duration * s.time_base), 3) for s in container.streams if s.duration}


def test_ray_cluster_gives_the_outputs_the_local_pool_gives(cluster, tmp_path):
    path = manifest(tmp_path)
    local = run_mimika("batch", str(path), "-o", "local", *NULL, "--workers", "2", cwd=tmp_path)
    remote = run_mimika(
        "batch", str(path), "-o", "ray", *NULL, "--engine", "ray", "--address", cluster["address"],
        cwd=tmp_path, env=cluster["env"],
    )  # fmt: skip
    assert local.returncode == remote.returncode == 1, remote.stderr
    assert remote.stderr.strip().splitlines()[-1].startswith("batch: 7 rendered, 1 failed, 0 skipped")
    ours, theirs = results(tmp_path / "local"), results(tmp_path / "ray")
    assert {i: r["status"] for i, r in ours.items()} == {i: r["status"] for i, r in theirs.items()}
    for ident, row in ours.items():
        other = theirs[ident]
        assert (other.get("digest"), other.get("seconds"), other.get("frames")) == (
            row.get("digest"), row.get("seconds"), row.get("frames")
        ), ident  # fmt: skip
        assert other["hash"] == row["hash"] and other.get("outputs") == row.get("outputs")
        assert other["worker"] != row["worker"]  # really another process
    for ident in ("plain", "joy", "sad", "replayed", "exported"):
        assert (tmp_path / "ray" / f"{ident}.null.json").read_bytes() == (
            tmp_path / "local" / f"{ident}.null.json"
        ).read_bytes()
    for name in ("exported.tsv", "exported.csv"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    for ident in ("video-a", "video-b"):
        here, there = (video_durations(tmp_path / d / f"{ident}.mp4") for d in ("local", "ray"))
        assert here == there and here["video"] == pytest.approx(ours[ident]["seconds"], abs=0.04)
    assert "jy" in theirs["bad"]["error"]
    assert leftovers(tmp_path / "ray") == []

    again = run_mimika(
        "batch", str(path), "-o", "ray", *NULL, "--engine", "ray", "--address", cluster["address"],
        cwd=tmp_path, env=cluster["env"],
    )  # fmt: skip
    assert again.stderr.strip().splitlines()[-1].startswith("batch: 0 rendered, 1 failed, 7 skipped")


def ray_task_pids(group: int) -> list[int]:
    """The cluster's worker processes running an item now (Ray titles them ray::run_item; each
    has a process group of its own, in the session `ray start` began)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                title = (entry / "cmdline").read_bytes()
                if title.startswith(b"ray::run_item") and os.getsid(int(entry.name)) == group:
                    found.append(int(entry.name))
            except (OSError, ProcessLookupError):
                continue
    return found


def test_a_killed_ray_worker_has_its_item_retried(cluster, tmp_path):
    rows = [{"id": "long", "text": LONG}, {"id": "after", "text": "After it."}]
    path = tmp_path / "m.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipeline", "batch", str(path), "-o", "out", *NULL, "--engine", "ray",
         "--address", cluster["address"], "--workers", "1"],
        cwd=tmp_path, env=cluster["env"], stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        wait_for(lambda: (out / ".partial" / "long.1").is_dir(), "the long item to start")
        (pid,) = wait_for(lambda: ray_task_pids(cluster["group"]), "its Ray worker")
        os.kill(pid, signal.SIGKILL)
        rest = proc.stderr.read()
        code = proc.wait(timeout=120)
    finally:
        proc.kill()
    assert code == 0, rest
    found = results(out)
    assert found["long"]["status"] == "done" and found["long"]["attempts"] == 2
    assert found["after"]["status"] == "done"
    assert "the Ray worker died" in rest and leftovers(out) == []


del start_batch, started_pid  # imported with the helpers above; the local engine's tests use them
