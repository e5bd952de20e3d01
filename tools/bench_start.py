"""How long the face takes to start (issue 25): the animator's set-up, cold and warm, and the
time from launching `mimika say` to its first frame on screen.

    .venv/bin/python tools/bench_start.py --runs 3

- animator start, each in a fresh process (nothing kept in memory): model load, the
  animator's set-up (seams' welds, levels of detail, decimated teeth) and the occlusion
  (the first frame's draw less the second's: the bake, or its load from the cache); the
  Python imports, the GL context and the whole first frame beside them; cold with an empty cache folder, warm with the one
  the cold run filled ($MIMIKA_CACHE_DIR, pipeline/cache.py);
- `mimika say "Hello there."` under Xvfb with the null audio sink (no sound card here):
  from the launch to the first swap its frame log records (live.frame_log), warm cache.
Medians of --runs; print them beside the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tools")]

from bench_render import start_xvfb  # noqa: E402

ONE_START = r"""
import json, sys, time
t0 = time.perf_counter()
from mimika.plugins.gl.camera import ViewConfig
from mimika.plugins.gl.offscreen import Offscreen
from mimika.plugins.nurbs.animator import NurbsAnimator, resolve_model
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.stages import BuildContext
context = BuildContext(registry=load_registry())
t1 = time.perf_counter()
resolve_model(sys.argv[1], context)
t2 = time.perf_counter()
animator = NurbsAnimator(NurbsAnimator.Config(model=sys.argv[1]), context)
t3 = time.perf_counter()
offscreen = Offscreen(animator.topology(), ViewConfig(size=(640, 640)), moving=True)
t4 = time.perf_counter()
offscreen.image(animator.mesh_at(0.0))
t5 = time.perf_counter()
offscreen.image(animator.mesh_at(0.0))
t6 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "model": t2 - t1, "animator": t3 - t2 - (t2 - t1),
                  "occlusion": (t5 - t4) - (t6 - t5), "gl context": t4 - t3, "first frame": t5 - t4}))
"""
PHASES = ("model", "animator", "occlusion")
"""What the bar (0.5 s) counts; the GL context and the first frame are printed beside it."""
LIMIT_S = 300
"""The longest one measured process may take."""


def one_start(model: str, cache: Path) -> dict[str, float]:
    env = {**os.environ, "MIMIKA_CACHE_DIR": str(cache)}
    done = subprocess.run(
        [sys.executable, "-c", ONE_START, model],
        env=env,
        capture_output=True,
        text=True,
        timeout=LIMIT_S,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def say_first_frame(cache: Path, folder: Path) -> float:
    """Seconds from launching `mimika say` to its first frame's swap."""
    frames = folder / "frames.jsonl"
    frames.unlink(missing_ok=True)
    command = [
        str(Path(sys.executable).with_name("mimika")), "say", "Hello there.",
        "--set", "audio.use=null", "--set", f"live.frame_log={frames}",
    ]  # fmt: skip
    env = {**os.environ, "MIMIKA_CACHE_DIR": str(cache)}
    launched = time.monotonic()  # the frame log's swap times are this clock's
    subprocess.run(command, env=env, capture_output=True, timeout=LIMIT_S, check=True)
    swaps = [json.loads(line)["swap"] for line in frames.read_text().splitlines()[1:]]
    return min(swaps) - launched


def print_start(model: str, runs: int) -> None:
    with tempfile.TemporaryDirectory() as name:
        cache = Path(name) / "cache"
        cold = one_start(model, cache)
        warm = [one_start(model, cache) for _ in range(runs)]
        line = ", ".join(f"{p} {cold[p]:.2f}" for p in PHASES)
        print(f"animator start, {model}, cold cache: {line}; sum {sum(cold[p] for p in PHASES):.2f} s")
        median = {p: statistics.median(w[p] for w in warm) for p in PHASES}
        line = ", ".join(f"{p} {median[p]:.2f}" for p in PHASES)
        total = statistics.median(sum(w[p] for p in PHASES) for w in warm)
        print(
            f"animator start, {model}, warm cache (median of {runs}): {line}; sum {total:.2f} s (bar 0.5 s)"
        )
        extra = ", ".join(
            f"{p} {statistics.median(w[p] for w in warm):.2f} s"
            for p in ("import", "gl context", "first frame")
        )
        print(f"  beside it (warm): {extra} (the first frame drawn, occlusion included)")
        server, _ = start_xvfb()
        try:
            firsts = [say_first_frame(cache, Path(name)) for _ in range(runs)]
        finally:
            if server is not None:
                server.terminate()
                server.wait(timeout=10)
        print(
            f"mimika say, launch to first frame (warm cache, null audio, median of {runs}): {statistics.median(firsts):.2f} s"
        )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--model", default="ict")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print_start(args.model, args.runs)
    print(f"load average now {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
