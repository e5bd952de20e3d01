"""mimika batch on the local engine, through the real command line: 50 items with 3 bad ones,
a worker killed mid-item, Ctrl-C, and reruns that skip what is already done."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import budgets
import pytest
from conftest import TESTS, run_mimika

pytestmark = budgets.RENDER

NULL = ("--set", "renderer.use=null", "--set", "renderer.fps=10")
WORDS = [
    "apple",
    "river",
    "stone",
    "cloud",
    "maple",
    "window",
    "garden",
    "silver",
    "orange",
    "candle",
    "bridge",
    "forest",
]
EMOTIONS = ["", "[joy] ", "[sadness 60%] ", "[surprise] ", "[anger 40%] "]
BAD_IDS = ("bad-text", "bad-missing", "bad-transcript")


def sentence(n: int) -> str:
    return f"{EMOTIONS[n % len(EMOTIONS)]}The {WORDS[n % 12]} and the {WORDS[(n * 5 + 3) % 12]}, number {n}."


def write_manifest(folder: Path, fixed: bool = False) -> Path:
    """50 items: inline texts, text files, transcripts, exports; 3 bad unless `fixed`."""
    (folder / "texts").mkdir(exist_ok=True)
    (folder / "broken.json").write_text('{"mouthCues": [{"start": 0, ')
    rows: list[dict] = []
    for n in range(47):
        row: dict = {"id": f"clip-{n:02d}", "text": sentence(n)}
        if n % 10 == 3:
            (folder / "texts" / f"{n}.txt").write_text(sentence(n))
            row = {"id": row["id"], "text_file": f"texts/{n}.txt"}
        if n in (5, 25):
            row = {"id": row["id"], "transcript": str(TESTS / "data" / "interop" / "hello.json")}
        if n == 7:
            row["export"] = ["json", "csv"]
        if n == 9:
            row["set"] = {"mapper.coarticulation": "linear"}
        rows.append(row)
    if fixed:
        (folder / "texts" / "late.txt").write_text("Here at last.")
    rows.insert(
        4,
        {"id": "bad-text", "text": "Hello [joy 60%] [jy] there." if not fixed else "Hello [joy 60%] there."},
    )
    rows.insert(20, {"id": "bad-missing", "text_file": "texts/late.txt"})
    bad_transcript = "broken.json" if not fixed else str(TESTS / "data" / "interop" / "hello.tsv")
    rows.insert(40, {"id": "bad-transcript", "transcript": bad_transcript})
    path = folder / "manifest.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def results(out: Path) -> dict[str, dict]:
    lines = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    by_id = {row["id"]: row for row in lines}
    assert len(by_id) == len(lines), "one line per item"
    return by_id


def leftovers(out: Path) -> list[str]:
    """Anything half-written: the partial folder's contents, temporary or .part files."""
    found = [p.name for p in out.iterdir() if ".part" in p.name or p.name.endswith(".tmp")]
    partial = out / ".partial"
    return found + ([str(p) for p in partial.rglob("*")] if partial.exists() else [])


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("batch")
    manifest = write_manifest(folder)
    run = run_mimika("batch", str(manifest), "-o", str(folder / "out"), *NULL, "--workers", "2", cwd=folder)
    return folder, manifest, run, results(folder / "out")


def test_fifty_items_with_three_bad_ones(first_run):
    folder, _manifest, run, found = first_run
    out = folder / "out"
    assert run.returncode == 1, run.stderr
    assert len(found) == 50
    done = {i for i, r in found.items() if r["status"] == "done"}
    failed = {i: r["error"] for i, r in found.items() if r["status"] == "failed"}
    assert len(done) == 47 and set(failed) == set(BAD_IDS)
    assert "jy" in failed["bad-text"] and "column" in failed["bad-text"]
    assert "late.txt" in failed["bad-missing"] and "not found" in failed["bad-missing"]
    assert "broken.json" in failed["bad-transcript"]
    assert run.stderr.strip().splitlines()[-1].startswith("batch: 47 rendered, 3 failed, 0 skipped")
    assert "] 50/50 47 done 3 failed " in run.stderr  # the progress bar's last line
    for ident in done:
        row = found[ident]
        assert row["seconds"] > 0.3 and row["wall"] > 0 and len(row["digest"]) == 64
        summary = json.loads((out / f"{ident}.null.json").read_text())
        assert summary["digest"] == row["digest"] and summary["frames"] == row["frames"]
        assert row["frames"] == pytest.approx(row["seconds"] * 10, abs=1)
    assert found["clip-07"]["outputs"] == ["clip-07.null.json", "clip-07.json", "clip-07.csv"]
    assert json.loads((out / "clip-07.json").read_text())["mouthCues"]
    assert not any((out / f"{i}.null.json").exists() for i in BAD_IDS)
    # same text, different items, same frames; different text, different frames
    assert found["clip-05"]["digest"] == found["clip-25"]["digest"]
    assert len({found[i]["digest"] for i in done}) == 46
    assert {r["worker"] for r in found.values()} and len({r["worker"] for r in found.values()}) == 2
    assert leftovers(out) == []


def test_rerun_renders_only_what_changed(first_run):
    folder, manifest, _, before = first_run
    out = folder / "out"
    write_manifest(folder, fixed=True)  # the three bad items mended
    (folder / "texts" / "13.txt").write_text("Something else entirely.")  # an input changed
    os.remove(out / "clip-23.null.json")  # an output gone missing
    kept = {p.name: p.stat().st_mtime_ns for p in out.glob("clip-*") if not p.name.startswith("clip-13")}
    again = run_mimika("batch", str(manifest), "-o", str(out), *NULL, "--workers", "2", cwd=folder)
    assert again.returncode == 0, again.stderr
    assert again.stderr.strip().splitlines()[-1].startswith("batch: 5 rendered, 0 failed, 45 skipped")
    after = results(out)
    assert {i for i, r in after.items() if r["status"] == "done"} == {*BAD_IDS, "clip-13", "clip-23"}
    assert after["clip-13"]["digest"] != before["clip-13"]["digest"]
    assert all(
        after[i]["digest"] == before[i]["digest"] for i in before if i.startswith("clip-") and i != "clip-13"
    )
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("clip-*") if p.name in kept} == kept

    third = run_mimika("batch", str(manifest), "-o", str(out), *NULL, cwd=folder)
    assert third.returncode == 0, third.stderr
    assert third.stderr.strip().splitlines()[-1].startswith("batch: 0 rendered, 0 failed, 50 skipped")
    last = results(out)
    assert {r["status"] for r in last.values()} == {"skipped"}
    assert all(last[i]["digest"] == after[i]["digest"] for i in after)


LONG = (
    "This sentence is long on purpose, so that the worker is still busy drawing its frames "
    "when the test kills it, and the batch has to give the item to a fresh worker instead."
)


def start_batch(folder: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "mimika.pipeline", "-v", "batch", *args],
        cwd=folder,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def wait_for(condition, what: str, seconds: float = 60.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        found = condition()
        if found:
            return found
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def started_pid(proc: subprocess.Popen, ident: str, attempt: int) -> int:
    """Read the -v log until item `ident` is handed to a worker; that worker's pid."""
    marker = f"batch: {ident} started on pid "
    for line in proc.stderr:
        if marker in line and f"(attempt {attempt})" in line:
            return int(line.split(marker)[1].split()[0])
    raise AssertionError(f"{ident} never started (attempt {attempt})")


def test_killed_worker_item_is_retried_then_given_up(tmp_path):
    rows = [
        {"id": "short-1", "text": "Before."},
        {"id": "long-a", "text": LONG},
        {"id": "long-b", "text": LONG + " Again."},
        {"id": "short-2", "text": "After."},
    ]
    manifest = tmp_path / "m.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out"
    proc = start_batch(tmp_path, str(manifest), "-o", "out", "--workers", "1", "--retries", "1", *NULL)
    try:
        kills = [("long-a", 1), ("long-b", 1), ("long-b", 2)]
        for ident, attempt in kills:
            pid = started_pid(proc, ident, attempt)
            wait_for(lambda i=ident, a=attempt: (out / ".partial" / f"{i}.{a}").is_dir(), f"{ident} to start")
            os.kill(pid, signal.SIGKILL)
        rest = proc.stderr.read()
        code = proc.wait(timeout=120)
    finally:
        proc.kill()
    found = results(out)
    assert code == 1, rest
    assert found["long-a"]["status"] == "done" and found["long-a"]["attempts"] == 2
    assert found["long-b"]["status"] == "failed" and found["long-b"]["attempts"] == 2
    assert "killed by SIGKILL on attempt 2 (--retries 1)" in found["long-b"]["error"]
    assert found["short-1"]["status"] == found["short-2"]["status"] == "done"
    assert (out / "long-a.null.json").exists() and not (out / "long-b.null.json").exists()
    assert rest.strip().splitlines()[-1].startswith("batch: 3 rendered, 1 failed, 0 skipped")
    assert leftovers(out) == []


def test_ctrl_c_stops_cleanly_and_results_stay_true(tmp_path):
    rows = [
        {"id": "first", "text": "Quick."},
        {"id": "long", "text": LONG},
        {"id": "never", "text": "Later."},
    ]
    manifest = tmp_path / "m.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out"
    proc = start_batch(
        tmp_path,
        str(manifest),
        "-o",
        "out",
        "--workers",
        "1",
        "--set",
        "renderer.use=video",
        "--set",
        "renderer.size=[64,64]",
    )
    try:
        started_pid(proc, "long", 1)
        wait_for(lambda: any((out / ".partial" / "long.1").glob("*.mp4")), "the encoder's file")
        os.killpg(proc.pid, signal.SIGINT)  # as the terminal sends it: to every process of the group
        rest = proc.stderr.read()
        code = proc.wait(timeout=60)
    finally:
        proc.kill()
    assert code == 130, rest
    found = results(out)
    assert found["first"]["status"] == "done" and (out / "first.mp4").stat().st_size > 0
    assert found["long"]["status"] == found["never"]["status"] == "interrupted"
    assert not (out / "long.mp4").exists() and not (out / "never.mp4").exists()
    assert "1 rendered, 0 failed, 0 skipped, 2 not run (stopped)" in rest.strip().splitlines()[-1]
    assert "Traceback" not in rest
    assert leftovers(out) == []
