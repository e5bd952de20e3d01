"""The face's speed figures (issue 14), the classic head and the fitted one in the same run.

    .venv/bin/python tools/bench_face.py                        # 40 s of speech, 3 runs
    .venv/bin/python tools/bench_face.py --seconds 20 --runs 3 --window

- floor: x264 alone, `ffmpeg -f lavfi -i testsrc2=s=640x640:r=30 -frames:v N -c:v libx264
  -preset ultrafast` for the N frames the main job writes;
- main job: marked text -> MP4 with profiles/default.yaml (640x640, 30 fps), as `mimika
  render` runs it, once per head; floor and heads take turns run after run (one machine
  load for all), and the medians are compared: main job / floor;
- per-frame split: each stage alone, the heads taking turns frame by frame: pose (track
  weights -> control nets), tessellate (the rest of mesh_at: surfaces, welds, meshes),
  draw (until the rasterizer is done), read back, encode (x264 and its RGB -> YUV); and
  beside it, on the frames between, "draw, every part" (the still layer off: the bust drawn
  in every frame as well, plugins/gl/still.py), the baseline of the layer's saving;
- tessellate is the whole posed face's tessellation (the issue's bar: <= 1 ms, or within
  2x of the classic head's);
- --window: the window renderer under Xvfb, paced at 60 Hz as the live loop is: fps and
  p99 of pose + draw + swap per frame, and p99 of the time between swaps (what a viewer
  sees), with each frame swapped at the next draw (`renderer.overlap`, the default: its
  rasterizing overlaps the wait and the next pose) and, the baseline, at the end of its own.
Each figure is a median; these machines differ 2-3x, so only the ratios travel.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tools")]

from bench_main_job import speech_text  # noqa: E402
from bench_render import speech_like_track, start_xvfb  # noqa: E402

from mimika.pipeline.plugins import load_registry  # noqa: E402
from mimika.pipeline.runner import build_pipeline, run_offline  # noqa: E402
from mimika.pipeline.scene import Scene  # noqa: E402
from mimika.pipeline.stages import BuildContext  # noqa: E402
from mimika.pipeline.text import parse_marked_text  # noqa: E402
from mimika.plugins.gl.camera import ViewConfig  # noqa: E402
from mimika.plugins.gl.offscreen import Offscreen  # noqa: E402
from mimika.plugins.nurbs.animator import NurbsAnimator  # noqa: E402

SIZE = (640, 640)
FPS = 30


def floor_seconds(frames: int, folder: Path) -> float:
    """Wall seconds for x264 alone to encode `frames` frames of ffmpeg's test source."""
    command = [
        "ffmpeg", "-loglevel", "error", "-y", "-f", "lavfi", "-i", f"testsrc2=s={SIZE[0]}x{SIZE[1]}:r={FPS}",
        "-frames:v", str(frames), "-c:v", "libx264", "-preset", "ultrafast", str(folder / "floor.mp4"),
    ]  # fmt: skip
    started = time.perf_counter()
    subprocess.run(command, check=True)
    return time.perf_counter() - started


def head_spec(spec: str) -> tuple[str, str | None]:
    """'ict' or 'ict:uniform': a model, and the animator's detail if given."""
    model, _, detail = spec.partition(":")
    return model, detail or None


def main_job(spec: str, text: str, folder: Path, tessellation: int | None) -> tuple[float, int]:
    """Wall seconds and frames for the default profile's render of `text` with head `spec`."""
    model, detail = head_spec(spec)
    overrides = [f"animator.model={model}", f"renderer.path={folder / (model + '.mp4')}"]
    if detail:
        overrides.append(f"animator.detail={detail}")
    if tessellation:
        overrides.append(f"animator.tessellation={tessellation}")
    pipeline = build_pipeline("default", overrides)
    started = time.perf_counter()
    try:
        result = run_offline(pipeline, parse_marked_text(text))
    finally:
        pipeline.close()
    return time.perf_counter() - started, result.frames


def animator(spec: str, tessellation: int, seconds: float) -> NurbsAnimator:
    model, detail = head_spec(spec)
    config = NurbsAnimator.Config(model=model, tessellation=tessellation, detail=detail or "adaptive")
    a = NurbsAnimator(config, BuildContext(registry=load_registry()))
    a.bind(speech_like_track(seconds))
    return a


def pose_only(a: NurbsAnimator, t: float) -> None:
    """Track weights -> posed control nets: the part of mesh_at before any tessellation."""
    weights = a.weights_at(t)
    if a.rig is not None:
        a.rig.skin_pose(a.rig.arkit_weights(weights))
    else:
        a.pose(weights)


def split(models: list[str], tessellation: int, frames: int) -> dict[str, dict[str, float]]:
    """Median ms of each stage alone per head; the heads take turns frame by frame."""
    stages = ("pose", "tessellate", "draw", "read back", "encode")
    rows: list[tuple[NurbsAnimator, Offscreen, av.CodecContext, dict[str, list[float]]]] = []
    for model in models:
        a = animator(model, tessellation, frames / FPS + 1)
        offscreen = Offscreen(a.topology(), ViewConfig(size=SIZE), moving=True)  # as the video renderer draws
        codec = av.CodecContext.create("libx264", "w")
        codec.width, codec.height = SIZE
        codec.pix_fmt = "yuv420p"
        codec.time_base = Fraction(1, FPS)
        codec.options = {"preset": "ultrafast", "tune": "animation", "crf": "20"}
        offscreen.image(a.mesh_at(0.0))  # bakes the occlusion once, before the timing
        rows.append((a, offscreen, codec, {s: [] for s in (*stages, EVERY_PART)}))
    for i in range(frames):
        t = i / FPS
        for a, offscreen, codec, times in rows:
            t0 = time.perf_counter()
            pose_only(a, t)
            t1 = time.perf_counter()
            mesh = a.mesh_at(t)  # poses again: tessellate is mesh_at less the pose
            t2 = time.perf_counter()
            draw_and_wait(offscreen, mesh)
            t3 = time.perf_counter()
            frame = av.VideoFrame(SIZE[0], SIZE[1], "rgb24")
            offscreen.read_into(frame.planes[0])
            t4 = time.perf_counter()
            frame.pts = i
            codec.encode(frame)
            t5 = time.perf_counter()
            pose = t1 - t0
            for stage, dt in zip(stages, (pose, t2 - t1 - pose, t3 - t2, t4 - t3, t5 - t4), strict=True):
                times[stage].append(1000 * dt)
            times[EVERY_PART].append(1000 * draw_every_part(offscreen, mesh))
    result: dict[str, dict[str, float]] = {}
    for model, (a, offscreen, codec, times) in zip(models, rows, strict=True):
        codec.encode(None)
        offscreen.release()
        result[model] = {s: statistics.median(v[5:]) for s, v in times.items()}
        result[model]["vertices"] = sum(p.vertex_count for p in a.topology())
        result[model]["triangles"] = sum(len(p.indices) for p in a.topology())
    return result


EVERY_PART = "draw, every part"
"""The split's baseline of the still layer's saving: the draw with the layer off."""


def draw_and_wait(offscreen: Offscreen, mesh) -> None:
    """Draw `mesh` and wait until the rasterizer is done with it."""
    offscreen.render(mesh)
    offscreen.finish()


def draw_every_part(offscreen: Offscreen, mesh) -> float:
    """Seconds of `draw_and_wait` with the still layer off (every part drawn, the bust too;
    a head with no still part: its plain draw again)."""
    scene = offscreen.scene
    still, scene.still = scene.still, [False] * len(scene.still)
    try:
        t0 = time.perf_counter()
        draw_and_wait(offscreen, mesh)
        return time.perf_counter() - t0
    finally:
        scene.still = still


def skin_tessellation(models: list[str], tessellation: int, frames: int = 300) -> dict[str, float]:
    """Median ms to tessellate every skin surface of a head (the classic head's one, the
    fitted head's face, scalp and mouth) from a posed net, heads taking turns: the issue's
    "tessellation of the whole posed face"."""
    jobs = []
    for model in models:
        a = animator(model, tessellation, 1.0)
        skins = [p for p in a.model.parts if p.kind in ("head", "skin")]
        rng = np.random.default_rng(0)
        work = []
        for part in skins:
            tess = a._tess[part.name]  # the animator's: an adaptive part's finest grid
            net = part.control + rng.normal(0.0, 1e-4, part.control.shape)  # a posed net
            work.append((tess, net, np.empty((tess.vertex_count, 6), np.float32), a.drawn_rows(part.name)))
        jobs.append((model, work, []))
    for _ in range(frames):
        for _, work, times in jobs:
            started = time.perf_counter()
            for tess, net, out, rows in work:
                tess.evaluate(net, out=out)
                if rows is not None:  # and the rows drawn taken out of it
                    np.take(out, rows, axis=0)
            times.append(1000 * (time.perf_counter() - started))
    return {model: statistics.median(times) for model, _, times in jobs}


def window(
    models: list[str], seconds: float, profile: str = "assistant"
) -> dict[tuple[str, bool], dict[str, float]]:
    """fps and p99 of pose + draw + swap per frame and of the time between swaps, paced at 60
    Hz under Xvfb, per head and with renderer.overlap on and off, with the live profile's
    animator and window settings (its tessellation, size and camera)."""
    from mimika.pipeline.profile import load_profile
    from mimika.plugins.gl.window import WindowRenderer

    server, _ = start_xvfb()
    result = {}
    try:
        for model, overlap in [(m, o) for m in models for o in (True, False)]:
            stages = load_profile(
                profile,
                load_registry(),
                [f"animator.model={model}", "renderer.vsync=false", f"renderer.overlap={overlap}"],
                ["animator", "renderer"],
            ).stages
            a = animator(model, stages["animator"].config.tessellation, seconds + 1)
            config = stages["renderer"].config
            assert isinstance(config, WindowRenderer.Config)
            renderer = WindowRenderer(config)
            renderer.open(Scene(parts=a.topology()))
            renderer.draw(a.mesh_at(0.0), 0.0)  # the occlusion bake, before the timing
            period, work, swaps = 1 / 60, [], []
            start = deadline = time.perf_counter()
            for i in range(round(seconds * 60)):
                t0 = time.perf_counter()
                renderer.draw(a.mesh_at(i * period), i * period)
                work.append(1000 * (time.perf_counter() - t0))
                swaps.append(renderer.last_swap_time)
                deadline += period
                pause = deadline - time.perf_counter()
                if pause > 0:
                    time.sleep(pause)
            elapsed = time.perf_counter() - start
            renderer.close()
            between = 1000 * np.diff(swaps[2:])
            result[model, overlap] = {
                "fps": len(work) / elapsed,
                "median": float(np.median(work)),
                "p99": float(np.percentile(work, 99)),
                "over": sum(w > 1000 / 60 for w in work) / len(work),
                "swap_p99": float(np.percentile(between, 99)),
            }
    finally:
        if server is not None:
            server.terminate()
            server.wait()
    return result


def print_split(models: list[str], tessellation: int, frames: int) -> None:
    print(f"per-frame split, each stage alone, median ms ({frames} frames, heads taking turns):")
    for model, row in split(models, tessellation, frames).items():
        extra = ("vertices", "triangles", EVERY_PART)
        stages = ", ".join(f"{k} {v:.2f}" for k, v in row.items() if k not in extra)
        total = sum(v for k, v in row.items() if k not in extra)
        print(
            f"  {model:8s} {stages}; sum {total:.2f} ({row['vertices']:.0f} vertices, {row['triangles']:.0f} triangles); "
            f"{EVERY_PART} (the still layer off) {row[EVERY_PART]:.2f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=40.0, help="about this much speech in the main job")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument(
        "--models", nargs="+", default=["classic", "ict:uniform", "ict"],
        help="heads, each a model with an optional :uniform or :adaptive detail",
    )  # fmt: skip
    parser.add_argument("--tessellation", type=int, default=64, help="the default profile's")
    parser.add_argument("--split-frames", type=int, default=150)
    parser.add_argument("--window", action="store_true", help="also time the window under Xvfb")
    parser.add_argument("--window-seconds", type=float, default=10.0)
    parser.add_argument("--no-main-job", action="store_true", help="only the split (and window)")
    parser.add_argument("--no-split", action="store_true", help="no per-frame split")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; {SIZE[0]}x{SIZE[1]} at {FPS} fps")
    if not args.no_main_job:
        text = speech_text(args.seconds)
        floors: list[float] = []
        jobs: dict[str, list[float]] = {m: [] for m in args.models}
        frames = 0
        with tempfile.TemporaryDirectory() as name:
            folder = Path(name)
            for run in range(args.runs):
                line = []
                for model in args.models:
                    wall, frames = main_job(model, text, folder, args.tessellation)
                    jobs[model].append(wall)
                    line.append(f"{model} {wall:.2f} s")
                floors.append(floor_seconds(frames, folder))
                print(f"run {run + 1}: floor {floors[-1]:.2f} s, " + ", ".join(line) + f" ({frames} frames)")
        floor = statistics.median(floors)
        print(f"floor (x264 alone, {frames} frames): median {floor:.2f} s")
        for model, walls in jobs.items():
            wall = statistics.median(walls)
            print(
                f"main job, {model}: median {wall:.2f} s = {wall / floor:.2f}x the floor, "
                f"{1000 * wall / frames:.1f} ms a frame"
            )
    if not args.no_split:
        print_split(args.models, args.tessellation, args.split_frames)
        skins = skin_tessellation(args.models, args.tessellation)
        base = skins.get("classic")
        print(
            "whole posed face tessellated (every skin surface), median: "
            + ", ".join(
                f"{m} {ms:.3f} ms" + (f" ({ms / base:.2f}x classic)" if base and m != "classic" else "")
                for m, ms in skins.items()
            )
        )
    if args.window:
        for (model, overlap), row in window(args.models, args.window_seconds).items():
            swapped = "at the next draw (overlap)" if overlap else "in its own draw"
            print(
                f"window (profile assistant), {model}, each frame swapped {swapped}: {row['fps']:.1f} fps, "
                f"pose + draw + swap median {row['median']:.2f} ms, p99 {row['p99']:.2f} ms, "
                f"{100 * row['over']:.1f}% of frames over 16.7 ms; between swaps p99 {row['swap_p99']:.2f} ms"
            )
    print(f"load average now {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
