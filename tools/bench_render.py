"""Offline rendering speed: per-frame split (pose, draw, read back, encode) and the whole
video renderer end to end (encoder thread beside drawing), as median of several runs.

    .venv/bin/python tools/bench_render.py                      # nurbs head if installed, else a sphere
    .venv/bin/python tools/bench_render.py --mesh sphere --rows 112 --seconds 60 --runs 3
    .venv/bin/python tools/bench_render.py --samples 0 4 --preset veryfast ultrafast
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mimika.pipeline.channels import ALL_CHANNELS, VISEMES
from mimika.pipeline.errors import MimikaError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import AudioTrack, Mesh, PartTopology, Scene
from mimika.pipeline.track import FaceTrack
from mimika.plugins.gl.camera import ViewConfig
from mimika.plugins.gl.offscreen import Offscreen
from mimika.plugins.gl.shapes import sphere_vertices, uv_sphere_topology
from mimika.plugins.gl.video import VideoRenderer


def speech_like_track(seconds: float) -> FaceTrack:
    """Visemes changing about 8 times a second, a blink every 3 s, joy rising and falling."""
    track = FaceTrack(ALL_CHANNELS)
    rng = np.random.default_rng(1)
    t = 0.0
    while t < seconds:
        viseme = VISEMES[int(rng.integers(1, len(VISEMES)))]
        for name in VISEMES:
            track.add_key(name, t, 1.0 if name == viseme else 0.0)
        t += 0.125
    for k in np.arange(0.0, seconds, 3.0):
        track.add_keys("blink", [k, k + 0.08, k + 0.16], [0.0, 1.0, 0.0])
    track.add_keys("joy", [0.0, seconds / 2, seconds], [0.0, 1.0, 0.0])
    return track


def mesh_source(
    kind: str, rows: int, seconds: float, tessellation: int | None = None
) -> tuple[str, tuple[PartTopology, ...], Callable]:
    if kind in ("nurbs", "auto"):
        try:
            factory = load_registry().get("animator", "nurbs").factory
            options = {"tessellation": tessellation} if tessellation else {}
            animator = factory(factory.Config(**options))
            animator.bind(speech_like_track(seconds))
            parts = animator.topology()
            counts = "+".join(str(p.vertex_count) for p in parts)

            def mesh_at(t: float) -> Mesh:
                return animator.mesh_at(t)

            if hasattr(animator, "weights_at") and hasattr(animator, "pose"):
                mesh_at.blend_only = lambda t: animator.pose(animator.weights_at(t))  # type: ignore[attr-defined]
            return f"nurbs animator ({counts} vertices)", parts, mesh_at
        except MimikaError as exc:
            if kind == "nurbs":
                raise
            print(f"(no nurbs animator: {exc}; using a sphere)")
    parts = (uv_sphere_topology(rows, rows),)

    def mesh_at(t: float) -> Mesh:
        return Mesh(vertices=(sphere_vertices(rows, rows, mouth_open=0.5 + 0.5 * np.sin(12 * t)),), time=t)

    return f"sphere {rows}x{rows} ({rows * rows} vertices)", parts, mesh_at


def split(parts, mesh_at, size, samples, preset, fps, frames=120) -> dict[str, tuple[float, float]]:
    """Each stage alone, one after another: (median, min) ms per frame. On a shared
    machine the minimum is the better guess at the uncontended cost."""
    config = ViewConfig(size=size, samples=samples)
    offscreen = Offscreen(parts, config)
    codec = av.CodecContext.create("libx264", "w")
    codec.width, codec.height = size
    codec.pix_fmt = "yuv420p"
    codec.time_base = Fraction(1) / Fraction(fps)
    codec.options = {"preset": preset, "tune": "animation", "crf": "20"}
    times: dict[str, list[float]] = {"pose": [], "draw": [], "read back": [], "encode": []}
    blend_only = getattr(mesh_at, "blend_only", None)
    blends: list[float] = []
    w, h = size
    for i in range(frames):
        t0 = time.perf_counter()
        mesh = mesh_at(i / fps)
        t1 = time.perf_counter()
        if blend_only is not None:  # the head's control net alone: the rest of a pose is tessellation
            blend_only(i / fps)
            blends.append((time.perf_counter() - t1) * 1000)
            t1 = time.perf_counter()
        offscreen.render(mesh)
        offscreen.finish()
        t2 = time.perf_counter()
        frame = av.VideoFrame(w, h, "rgb24")
        offscreen.read_into(frame.planes[0])
        t3 = time.perf_counter()
        frame.pts = i
        codec.encode(frame)
        t4 = time.perf_counter()
        for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            times[key].append(dt * 1000)
    codec.encode(None)
    offscreen.release()
    result = {key: (statistics.median(values[10:]), min(values[10:])) for key, values in times.items()}
    if blends:
        pose_med, pose_min = result.pop("pose")
        blend = (statistics.median(blends[10:]), min(blends[10:]))
        result = {
            "pose (weights + control net)": blend,
            "tessellate (rest of mesh_at)": (pose_med - blend[0], pose_min - blend[1]),
            **result,
        }
    return result


def end_to_end(parts, mesh_at, size, samples, preset, fps, seconds) -> tuple[float, float]:
    """Wall and CPU seconds (all threads) for the video renderer to write `seconds` of video with audio."""
    rate = 22050
    audio = AudioTrack((0.1 * np.sin(np.arange(int(seconds * rate)) * 0.05)).astype(np.float32), rate)
    frames = round(seconds * fps)
    with tempfile.TemporaryDirectory() as folder:
        config = VideoRenderer.Config(
            path=Path(folder) / "bench.mp4", size=size, fps=fps, samples=samples, preset=preset
        )
        renderer = VideoRenderer(config)
        started, cpu = time.perf_counter(), time.process_time()
        renderer.open(Scene(parts=parts, duration=frames / fps, audio=audio))
        for i in range(frames):
            renderer.draw(mesh_at(i / fps), i / fps)
        renderer.close()
        return time.perf_counter() - started, time.process_time() - cpu


def start_xvfb() -> tuple[subprocess.Popen | None, str]:
    """A private X server, unless DISPLAY is already set."""
    if os.environ.get("DISPLAY"):
        return None, os.environ["DISPLAY"]
    number = 140 + os.getpid() % 100
    while os.path.exists(f"/tmp/.X11-unix/X{number}"):
        number += 1
    server = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"])
    while not os.path.exists(f"/tmp/.X11-unix/X{number}"):
        time.sleep(0.05)
    os.environ["DISPLAY"] = f":{number}"
    return server, f":{number}"


def bench_window(name, parts, mesh_at, size, samples, seconds, runs) -> None:
    """Paced at 60 Hz as the live loop is: pose + draw + swap per frame, then sleep to the deadline."""
    from mimika.plugins.gl.window import WindowRenderer

    server, display = start_xvfb()
    try:
        for run in range(runs):
            renderer = WindowRenderer(WindowRenderer.Config(size=size, samples=samples, vsync=False))
            renderer.open(Scene(parts=parts))
            period = 1 / 60
            work, swaps, poses = [], [], []
            start = time.perf_counter()
            deadline = start
            for i in range(round(seconds * 60)):
                t0 = time.perf_counter()
                mesh = mesh_at(i * period)
                t1 = time.perf_counter()
                renderer.draw(mesh, i * period)
                work.append((time.perf_counter() - t0) * 1000)
                poses.append((t1 - t0) * 1000)
                swaps.append(renderer.last_swap_time)
                deadline += period
                pause = deadline - time.perf_counter()
                if pause > 0:
                    time.sleep(pause)
            elapsed = time.perf_counter() - start
            renderer.close()
            intervals = np.diff(swaps[2:]) * 1000  # with overlap, the first draw swaps nothing
            print(
                f"window {size[0]}x{size[1]} on {display}, {name}, samples={samples}, run {run + 1}: "
                f"{len(work) / elapsed:.1f} fps; pose+draw+swap median {np.median(work):.2f} ms, "
                f"p99 {np.percentile(work, 99):.2f} ms, max {max(work):.2f} ms; "
                f"of which pose median {np.median(poses):.2f} ms; "
                f"swap interval p99 {np.percentile(intervals, 99):.2f} ms; "
                f"frames over 16.7 ms: {sum(w > 1000 / 60 for w in work)}/{len(work)}"
            )
    finally:
        if server is not None:
            server.terminate()
            server.wait()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", choices=["auto", "nurbs", "sphere"], default="auto")
    parser.add_argument("--rows", type=int, default=112, help="sphere grid side")
    parser.add_argument("--tessellation", type=int, help="nurbs head grid side (default: the animator's, 96)")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--size", type=int, default=640)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--samples", type=int, nargs="+", default=[VideoRenderer.Config().samples])
    parser.add_argument("--preset", nargs="+", default=[VideoRenderer.Config().preset])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--window", action="store_true", help="time the window renderer under Xvfb instead")
    args = parser.parse_args()
    size = (args.size, args.size)
    name, parts, mesh_at = mesh_source(args.mesh, args.rows, args.seconds, args.tessellation)
    if args.window:
        bench_window(name, parts, mesh_at, size, args.samples[0], args.seconds, args.runs)
        return
    print(f"mesh: {name}; {args.size}x{args.size} at {args.fps:g} fps, {args.seconds:g} s, {args.runs} runs")
    for samples in args.samples:
        for preset in args.preset:
            parts_ms = split(parts, mesh_at, size, samples, preset, args.fps)
            results = [
                end_to_end(parts, mesh_at, size, samples, preset, args.fps, args.seconds)
                for _ in range(args.runs)
            ]
            walls = [wall for wall, _ in results]
            wall = statistics.median(walls)
            cpu = statistics.median(c for _, c in results)
            shown = ", ".join(f"{k} {med:.2f} (min {low:.2f})" for k, (med, low) in parts_ms.items())
            total = sum(med for med, _ in parts_ms.values())
            runs = ", ".join(f"{w:.2f}" for w in walls)
            per_frame = wall / (args.seconds * args.fps) * 1000
            print(f"samples={samples} preset={preset}")
            print(f"    per frame, each stage alone, median ms: {shown}; sum {total:.2f}")
            print(
                f"    end to end: {wall:.2f} s for {args.seconds:g} s (runs {runs}), "
                f"{args.seconds / wall:.2f}x real time, {per_frame:.2f} ms/frame; "
                f"CPU {cpu:.2f} s over all threads ({cpu / wall:.2f} cores busy)"
            )
    print(f"load average now: {', '.join(f'{x:.2f}' for x in os.getloadavg())} (2 cores, shared)")


if __name__ == "__main__":
    main()
