"""Per-frame animator cost of the classic head and the fitted ICT head, in the same run.

    .venv/bin/python tools/bench_heads.py [--frames 300] [--tessellation 96]

Poses and tessellates every part (`mesh_at`) along a track of visemes changing eight
times a second, joy rising and one blink; prints the median and p90 per frame and the
vertex and triangle counts, so the two heads are compared on one machine at one time.
With --draw it also draws each frame offscreen at 640 x 640 (the default profile's size)
and reads it back, and prints that median too (the renderer's cost on this machine).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mimika.pipeline.channels import ALL_CHANNELS, VISEMES
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.stages import BuildContext
from mimika.pipeline.track import FaceTrack
from mimika.plugins.gl.camera import ViewConfig
from mimika.plugins.gl.offscreen import Offscreen
from mimika.plugins.nurbs.animator import NurbsAnimator


def speech_track(seconds: float = 10.0) -> FaceTrack:
    track = FaceTrack(ALL_CHANNELS)
    keys = np.arange(0.0, seconds, 0.125)
    for k, viseme in enumerate(VISEMES[1:]):
        track.add_keys(viseme, list(keys), list(((np.arange(len(keys)) + k) % 14 == 0).astype(float)))
    track.add_keys("joy", [0.0, seconds], [0.0, 1.0])
    track.add_keys("blink", [0.0, 5.0, 5.1, 5.2], [0.0, 0.0, 1.0, 0.0])
    track.finished = True
    return track


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--tessellation", type=int, default=96)
    parser.add_argument("--draw", action="store_true", help="also draw and read back each frame")
    parser.add_argument("--models", nargs="+", default=["classic", "ict"])
    args = parser.parse_args(argv)
    track = speech_track()
    animators, screens = [], []
    for model in args.models:
        config = NurbsAnimator.Config(model=model, tessellation=args.tessellation)
        animator = NurbsAnimator(config, BuildContext(registry=load_registry()))
        animator.bind(track)
        animators.append(animator)
        screens.append(Offscreen(animator.topology(), ViewConfig(size=(640, 640))) if args.draw else None)
    times: list[list[float]] = [[] for _ in animators]
    draws: list[list[float]] = [[] for _ in animators]
    for i in range(args.frames):  # the heads take turns each frame: one machine load for all
        for k, (animator, offscreen) in enumerate(zip(animators, screens, strict=True)):
            start = time.perf_counter()
            mesh = animator.mesh_at(i / 30.0)
            times[k].append(time.perf_counter() - start)
            if offscreen is not None:
                start = time.perf_counter()
                offscreen.image(mesh)
                draws[k].append(time.perf_counter() - start)
    for model, animator, offscreen, t, d in zip(args.models, animators, screens, times, draws, strict=True):
        if offscreen is not None:
            offscreen.release()
        vertices = sum(p.vertex_count for p in animator.topology())
        triangles = sum(len(p.indices) for p in animator.topology())
        drawn = f", draw + read back median {1000 * statistics.median(d):.2f} ms" if d else ""
        print(
            f"{model:8s} mesh_at median {1000 * statistics.median(t):.2f} ms, "
            f"p90 {1000 * np.percentile(t, 90):.2f} ms{drawn}; {vertices} vertices, {triangles} triangles"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
