"""Batch throughput on this machine: clips per minute at 1 and 2 workers on the local pool
and on a Ray head started here, the scaling ratio, Ray's overhead per item, peak memory per
worker, and a 1,000-item manifest of short sentences to the null renderer. docs/batch.md
quotes its figures.

    .venv/bin/python tools/bench_batch.py                          # everything (~8 min on 2 cores)
    .venv/bin/python tools/bench_batch.py --no-ray --big 0 --video-items 4
    .venv/bin/python tools/bench_batch.py --json batch-bench.json

Each run is the real command line (`python -m mimika.pipeline batch`), timed from outside, so the
figures include start-up: the pool's workers, Ray's connection. "steady" is the rate between
the first and the last item to finish, which leaves start-up out.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SUBJECTS = ["apple", "river", "stone", "cloud", "maple", "window", "garden", "silver", "orange", "candle"]
VERBS = ["shines", "waits", "falls", "turns", "sings", "rests", "grows", "glows"]
MOODS = ["", "[joy] ", "[sadness 50%] ", "[surprise] ", "[anger 30%] "]
RENDERERS = {
    "null": ["--set", "renderer.use=null"],
    "video 640x640": ["--set", "renderer.use=video", "--set", "renderer.size=[640,640]"],
}


def sentence(n: int) -> str:
    """A short sentence (about 1.5 to 2.5 s of speech), different for every n."""
    return f"{MOODS[n % 5]}The {SUBJECTS[n % 10]} {VERBS[n // 10 % 8]} by the door, number {n}."


def write_manifest(path: Path, items: int) -> Path:
    path.write_text(
        "".join(json.dumps({"id": f"s{n:05d}", "text": sentence(n)}) + "\n" for n in range(items))
    )
    return path


def run_batch(
    manifest: Path,
    out: Path,
    engine: str,
    workers: int,
    renderer: list[str],
    env: dict[str, str],
    address: str | None,
) -> dict[str, Any]:
    command = [sys.executable, "-m", "mimika.pipeline", "-q", "batch", str(manifest), "-o", str(out)]
    command += ["--engine", engine, "--workers", str(workers), *renderer]
    command += ["--address", address] if address else []
    load_before = os.getloadavg()[0]
    cpu_before = children_cpu()
    started = time.perf_counter()
    proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - started
    cpu = children_cpu() - cpu_before
    if proc.returncode != 0:
        raise SystemExit(
            f"bench_batch: {engine} x{workers} failed ({proc.returncode}):\n{proc.stderr[-2000:]}"
        )
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    # other processes share the cores: the load average says how much of them this run had
    found = summarize(rows, wall)
    # The command's CPU time and its local workers' (a Ray worker is no child of the command:
    # on Ray this is the driver's own cost per item, the figure that bounds one driver).
    found["cpu_ms_per_item"] = round(1000 * cpu / max(len(rows), 1), 1)
    return {**found, "load_before": round(load_before, 2), "load_after": round(os.getloadavg()[0], 2)}


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def summarize(rows: list[dict[str, Any]], wall: float) -> dict[str, Any]:
    done = [r for r in rows if r["status"] == "done"]
    ended = sorted(r["ended"] for r in done)
    steady = (
        (len(ended) - 1) / (ended[-1] - ended[0]) * 60 if len(ended) > 2 and ended[-1] > ended[0] else 0.0
    )
    per_worker: dict[str, float] = {}
    for row in done:
        per_worker[row["worker"]] = max(per_worker.get(row["worker"], 0.0), row["peak_rss_mb"])
    speech = sum(r["seconds"] for r in done)
    return {
        "items": len(rows),
        "done": len(done),
        "failed": sum(1 for r in rows if r["status"] == "failed"),
        "wall_s": round(wall, 2),
        "clips_per_min": round(60 * len(done) / wall, 1),
        "steady_clips_per_min": round(steady, 1),
        "speech_s": round(speech, 1),
        "speech_per_wall": round(speech / wall, 3),
        "item_wall_median_s": round(statistics.median(r["wall"] for r in done), 3),
        "workers_seen": len(per_worker),
        "peak_rss_mb_max": max(per_worker.values()),
        "peak_rss_mb_median": round(statistics.median(per_worker.values()), 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--items", type=int, default=40, help="Items per null-renderer run.")
    parser.add_argument("--video-items", type=int, default=12, help="Items per 640x640 video run.")
    parser.add_argument("--big", type=int, default=1000, help="Items of the big null run (0: skip it).")
    parser.add_argument("--no-ray", action="store_true", help="Leave the Ray engine out.")
    parser.add_argument("--no-local", action="store_true", help="Leave the local pool out (not the big run).")
    parser.add_argument("--json", type=Path, help="Also write the figures here.")
    args = parser.parse_args()

    figures: dict[str, Any] = {"cpus": len(os.sched_getaffinity(0)), "runs": []}
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as temp:
        folder = Path(temp)
        manifests = {
            "null": write_manifest(folder / "null.jsonl", args.items),
            "video 640x640": write_manifest(folder / "video.jsonl", args.video_items),
        }
        engines: list[tuple[str, Any]] = [] if args.no_local else [("local", None)]
        cluster_context = None
        if not args.no_ray:
            from mimika.plugins.batch.ray_local import local_cluster

            cluster_context = local_cluster(cpus=2)
            engines.append(("ray", cluster_context.__enter__()))
        try:
            for renderer, extra in RENDERERS.items():
                if not (args.video_items if renderer.startswith("video") else args.items):
                    continue
                for engine, cluster in engines:
                    for workers in (1, 2):
                        out = folder / f"{renderer.split()[0]}-{engine}-{workers}"
                        env = cluster.env if cluster else dict(os.environ)
                        found = run_batch(
                            manifests[renderer],
                            out,
                            engine,
                            workers,
                            extra,
                            env,
                            cluster.address if cluster else None,
                        )
                        found.update(renderer=renderer, engine=engine, workers=workers)
                        figures["runs"].append(found)
                        print(json.dumps(found), flush=True)
        finally:
            if cluster_context is not None:
                cluster_context.__exit__(None, None, None)
        if args.big:
            big = write_manifest(folder / "big.jsonl", args.big)
            found = run_batch(big, folder / "big", "local", 2, RENDERERS["null"], dict(os.environ), None)
            found.update(renderer="null", engine="local", workers=2, big=True)
            figures["runs"].append(found)
            print(json.dumps(found), flush=True)
    figures["derived"] = derive(figures["runs"])
    print_table(figures)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


def derive(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Scaling 1 -> 2 workers, and Ray's cost per item beside the local pool at 1 worker."""
    by = {(r["renderer"], r["engine"], r["workers"]): r for r in runs if not r.get("big")}
    derived: dict[str, Any] = {}
    for (renderer, engine, workers), run in by.items():
        if workers == 2 and (renderer, engine, 1) in by:
            one = by[(renderer, engine, 1)]
            derived[f"scaling {renderer} {engine}"] = {
                "total": ratio(run["clips_per_min"], one["clips_per_min"]),
                "steady": ratio(run["steady_clips_per_min"], one["steady_clips_per_min"]),
            }
    for renderer in RENDERERS:
        for workers in (1, 2):
            local, ray = by.get((renderer, "local", workers)), by.get((renderer, "ray", workers))
            if local and ray and local["steady_clips_per_min"] and ray["steady_clips_per_min"]:
                derived[f"ray overhead {renderer} x{workers}"] = {
                    "steady_ms_per_item": round(
                        60e3 / ray["steady_clips_per_min"] - 60e3 / local["steady_clips_per_min"], 1
                    ),
                    "total_s": round(ray["wall_s"] - local["wall_s"], 2),
                }
    return derived


def ratio(a: float, b: float) -> float | None:
    return round(a / b, 2) if a and b else None


COLUMNS = (
    "renderer", "engine", "workers", "done", "wall_s", "clips_per_min", "steady_clips_per_min",
    "speech_per_wall", "item_wall_median_s", "cpu_ms_per_item", "peak_rss_mb_median", "load_before",
)  # fmt: skip


def print_table(figures: dict[str, Any]) -> None:
    print(f"\n{figures['cpus']} CPUs")
    print("| " + " | ".join(COLUMNS) + " |")
    print("| " + " | ".join("---" for _ in COLUMNS) + " |")
    for run in figures["runs"]:
        print("| " + " | ".join(str(run.get(c, "")) for c in COLUMNS) + " |")
    for name, value in figures["derived"].items():
        print(f"{name}: {value}")


if __name__ == "__main__":
    main()
