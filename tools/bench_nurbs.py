"""Benchmark the NURBS engine: frame cost of the fast tessellator, and the three methods per point.

Prints medians of many runs:
1. the built-in head (750 control points) at 64, 128 and 256 vertices a side, points
   and normals into the float32 (N, 6) layout, plain and with rational weights, with
   the cost per vertex (linear growth shows as a flat ns/vertex column);
2. fast against polynomial and reference evaluation, per point, as ratios;
3. the whole animator frame (head, eyes, lids) at the default tessellation.

Run: .venv/bin/python tools/bench_nurbs.py [--repeats N]
OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are used as the environment has them.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mimika.plugins.nurbs.animator import NurbsAnimator
from mimika.plugins.nurbs.model import classic_model_path, load_model
from mimika.plugins.nurbs.surface import NurbsSurface


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 10) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1e3)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args(argv)
    env = {
        k: os.environ.get(k, "(unset)")
        for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_NUM_THREADS")
    }
    cpu = platform.processor() or platform.machine()
    print(f"machine: {cpu}, {os.cpu_count()} cores; numpy {np.__version__}")
    print("environment: " + ", ".join(f"{k}={v}" for k, v in env.items()))
    head = load_model(classic_model_path()).head
    n, m = head.control.shape[:2]
    rng = np.random.default_rng(0)
    weights = rng.uniform(0.5, 2.0, (n, m))
    plain = head.surface()
    rational = NurbsSurface(head.control, weights, head.knots_u, head.knots_v, 3, 3, closed_u=True)

    print(f"\n1. fast tessellator, head net {n} x {m} = {n * m} control points, degree 3, closed u")
    print(f"{'vertices':>14} {'plain ms':>9} {'ns/vertex':>10} {'rational ms':>12} {'ns/vertex':>10}")
    for side in (64, 128, 256):
        count = side * side
        row = [f"{side}x{side}={count}"]
        for surface, w in ((plain, None), (rational, weights)):
            tess = surface.tessellator(side, side)
            out = np.empty((count, 6), np.float32)
            ms = median_ms(lambda t=tess, o=out, w=w: t.evaluate(head.control, w, out=o), args.repeats)
            row += [f"{ms:.3f}", f"{ms * 1e6 / count:.1f}"]
        print(f"{row[0]:>14} {row[1]:>9} {row[2]:>10} {row[3]:>12} {row[4]:>10}")

    print("\n2. per point, rational head net, points and normals")
    tess = rational.tessellator(128, 128)
    out = np.empty((128 * 128, 6), np.float32)
    fast_ms = median_ms(lambda: tess.evaluate(head.control, weights, out=out), args.repeats)
    fast_ns = fast_ms * 1e6 / (128 * 128)
    u = rng.uniform(0, 1, 128 * 128)
    v = rng.uniform(0, 1, 128 * 128)
    poly_ms = median_ms(lambda: rational.evaluate(u, v, method="polynomial"), max(5, args.repeats // 30), 2)
    poly_ns = poly_ms * 1e6 / len(u)
    few = 40
    ref_ms = median_ms(lambda: rational.evaluate(u[:few], v[:few], method="reference"), 5, 1)
    ref_ns = ref_ms * 1e6 / few
    print(f"   fast (tessellation, float32): {fast_ns:10.1f} ns/point")
    print(f"   polynomial (Horner, numpy):   {poly_ns:10.1f} ns/point   fast is {poly_ns / fast_ns:7.0f}x")
    print(f"   reference (Cox-de Boor):      {ref_ns:10.1f} ns/point   fast is {ref_ns / fast_ns:7.0f}x")

    print("\n3. whole animator frame (head, 2 eyes, 4 lids, cavity, 2 teeth arcs), pose from 3 targets")
    for size in (96, 128):
        animator = NurbsAnimator(NurbsAnimator.Config(tessellation=size))
        weights_now = {"aa": 0.6, "ou": 0.3, "joy": 0.5, "blink": 0.2, "gaze_x": 0.1}
        animator.weights_at = lambda t, w=weights_now: w  # a fixed pose, without a track's sampling
        ms = median_ms(lambda a=animator: a.mesh_at(0.0), max(50, args.repeats // 3))
        print(f"   tessellation {size}: {ms:.3f} ms per frame")
    print("\n(the machine is shared with other jobs: figures vary between runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
