"""mimika batch --engine ray on a real Ray cluster that the test starts on this machine
(`ray start --head` on loopback, token-protected, its processes stopped by pid at the end): the same
manifest gives the same outputs as the local engine, and a Ray worker killed mid-item has
its item retried."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import av
import budgets
import pytest
from ci import missing
from conftest import TESTS, run_mimika
from test_batch import LONG, NULL, leftovers, results, wait_for

from mimika.plugins.batch.ray_local import local_cluster, task_pids

pytestmark = budgets.RENDER


try:
    import ray  # noqa: F401
except ImportError:
    missing("Ray is not installed (pip install 'mimika[batch]')", module=True)


@pytest.fixture(scope="module")
def cluster():
    with local_cluster(cpus=2) as head:
        yield head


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
        "batch", str(path), "-o", "ray", *NULL, "--engine", "ray", "--address", cluster.address,
        cwd=tmp_path, env=cluster.env,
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
        "batch", str(path), "-o", "ray", *NULL, "--engine", "ray", "--address", cluster.address,
        cwd=tmp_path, env=cluster.env,
    )  # fmt: skip
    assert again.stderr.strip().splitlines()[-1].startswith("batch: 0 rendered, 1 failed, 7 skipped")


def test_a_killed_ray_worker_has_its_item_retried(cluster, tmp_path):
    rows = [{"id": "long", "text": LONG}, {"id": "after", "text": "After it."}]
    path = tmp_path / "m.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mimika.pipeline", "batch", str(path), "-o", "out", *NULL, "--engine", "ray",
         "--address", cluster.address, "--workers", "1"],
        cwd=tmp_path, env=cluster.env, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        wait_for(lambda: (out / ".partial" / "long.1").is_dir(), "the long item to start")
        (pid,) = wait_for(lambda: task_pids(cluster.session), "its Ray worker")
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
