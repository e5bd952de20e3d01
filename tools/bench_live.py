"""Live playback figures: say() latency, lip-sync offset and drift, underruns.

    python tools/bench_live.py --private-pulse                   # 60 s session
    python tools/bench_live.py --private-pulse --seconds 600     # the 10-minute session
    python tools/bench_live.py --private-pulse --seconds 120 --hogs 2   # beside two CPU hogs

- latency: from say() to the first sample written to the sink, and to the first
  sample heard (its DAC time), for utterances said while idle (median of --utterances).
- interrupt: from interrupt() to the end of the fade reaching the speaker (its DAC time).
- sync: a session of continuous speech (espeak), frames drawn at the renderer's rate;
  the frame log and the sink's block log go through tools/sync_report.py.
The profile's sink plays (`pulse` in `say`); `--set audio.use=sounddevice` measures the
PortAudio sink instead, where `--set audio.latency=low` trades underrun safety for latency. `--private-pulse` starts a
PulseAudio null sink of its own (tests/pulse_server.py), so
the figures come from a real audio server on machines without a sound card.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "tests" / "testdist"), str(ROOT / "tools")]

from mimika.pipeline.errors import MimikaError  # noqa: E402
from mimika.pipeline.live import LiveConfig, LiveDriver  # noqa: E402
from mimika.pipeline.runner import build_pipeline  # noqa: E402

PARAGRAPH = (
    "Hello! [joy 60%] Nice to see you again. I have been thinking about the sea, and how the light "
    "moves on the water in the late afternoon. [surprise 50%] Did you know that some waves cross whole "
    "oceans before they break? [neutral] Let us talk about it for a while."
)


def build(profile: str, renderer: str, log_path: Path, frame_log: Path | None, fps: float, extra=()):
    overrides = [
        *extra,
        f"renderer.use={renderer}",
        f"audio.log={log_path}",
        f"renderer.fps={fps}",
    ]
    try:
        pipeline = build_pipeline(profile, overrides)
        label = f"profile {profile}"
    except MimikaError as exc:  # the head model is not there yet: keep espeak, a small test face
        pipeline = build_pipeline(profile, [*overrides, "mapper.use=open", "animator.use=triangle"])
        label = f"espeak + the tests' one-triangle face (profile {profile} did not build: {exc})"
    stages = (pipeline.synthesizer, pipeline.mapper, pipeline.animator, pipeline.renderer, pipeline.audio)
    config = LiveConfig(fps=fps, frame_log=str(frame_log) if frame_log else None)
    return LiveDriver(*stages, config), pipeline, label


def driver_fade_ms() -> float:
    return 1e3 * LiveConfig().fade


def heard_at(sink, sample: int) -> float | None:
    """Monotonic time sample `sample` reached the speaker, from the block log."""
    for start, frames, dac in sink.clock.log or ():
        if start <= sample < start + frames:
            return dac + (sample - start) / sink.sample_rate
    return None


def latency_run(args, workdir: Path) -> tuple[list[float], list[float], int]:
    driver, pipeline, label = build(
        args.profile, args.renderer, workdir / "lat_blocks.jsonl", None, args.fps, args.set
    )
    written, heard = [], []
    try:
        driver.start()
        time.sleep(0.5)
        for n in range(args.utterances):
            handle = driver.say(f"Hello, this is number {n + 1}.")
            if not handle.wait(30) or handle.first_write_at is None:
                import faulthandler

                faulthandler.dump_traceback(all_threads=True)
                raise SystemExit(f"utterance {handle} did not play (driver error: {driver.error})")
            written.append(handle.first_write_at - handle.said_at)
            at = heard_at(driver.sink, handle.start_sample)
            if at is not None:
                heard.append(at - handle.said_at)
            time.sleep(0.1)
        underruns = driver.underruns
    finally:
        driver.close()
        pipeline.close()
    print(f"  stages: {label}", flush=True)
    return written, heard, underruns


def monitor_check(recorded, arrivals, session, blocks, rate: int) -> dict | None:
    """Independent of the DAC times: when did the monitor of the null sink actually carry each
    stretch of session audio, against when the block log says it was heard?"""
    import numpy as np
    import sync_report

    if not arrivals or len(recorded) < rate:
        return None
    ends = np.array([b for _, b in arrivals], dtype=np.float64) / 4
    times = np.array([t for t, _ in arrivals])
    dac = np.array([b["dac"] for b in blocks])
    starts = np.array([b["sample"] for b in blocks], dtype=np.float64)
    window, search = int(0.4 * rate), int(0.3 * rate)
    found = []
    for k0 in range(0, len(recorded) - window, rate):
        segment = recorded[k0 : k0 + window]
        if float(np.sqrt(np.mean(segment**2))) < 0.02:
            continue
        arrival = float(np.interp(k0 + window, ends, times)) - window / rate  # first sample's arrival
        predicted = int(sync_report.heard_from_blocks(np.array([arrival]), blocks, rate)[0] * rate)
        lo = max(0, predicted - search)
        haystack = session[lo : predicted + search + window]
        if len(haystack) < window:
            continue
        n = 1 << int(np.ceil(np.log2(len(haystack) + window)))
        corr = np.fft.irfft(np.fft.rfft(haystack, n) * np.conj(np.fft.rfft(segment, n)), n)
        lag = int(np.argmax(corr[: len(haystack) - window + 1]))
        match = haystack[lag : lag + window]
        ncc = float(np.dot(match, segment) / ((np.linalg.norm(match) * np.linalg.norm(segment)) or 1.0))
        if ncc < 0.95:
            continue
        actual = lo + lag
        heard_dac = float(np.interp(actual, starts, dac))
        found.append((arrival, 1e3 * (arrival - heard_dac)))
    if len(found) < 3:
        return None
    at = np.array([f[0] for f in found])
    diff = np.array([f[1] for f in found])
    slope = float(np.polyfit((at - at[0]) / 60.0, diff, 1)[0])
    return {
        "windows": len(found),
        "median_ms": float(np.median(diff)),
        "p95_abs_ms": float(np.percentile(np.abs(diff - np.median(diff)), 95)),
        "drift_ms_per_min": slope,
    }


def interrupt_run(args, workdir: Path, server) -> list[float]:
    """interrupt() -> the end of the fade reaching the speaker (DAC time of its last sample)."""
    driver, pipeline, _ = build(
        args.profile, args.renderer, workdir / "int_blocks.jsonl", None, args.fps, args.set
    )
    heard = []
    try:
        driver.start()
        for _ in range(5):
            handle = driver.say(PARAGRAPH)
            while driver.sink.clock.now() < (handle.start or 1e9) + 1.0:
                time.sleep(0.01)
            called = time.monotonic()
            driver.interrupt()
            end = driver.sink.buffer.end
            time.sleep(0.5)
            at = heard_at(driver.sink, end - 1)
            if at is not None:
                heard.append(at - called)
    finally:
        driver.close()
        pipeline.close()
    return heard


def sync_run(args, workdir: Path, server=None) -> dict:
    import numpy as np
    import sync_report

    from mimika.pipeline.audio import concat_chunks

    blocks, frames = workdir / "blocks.jsonl", workdir / "frames.jsonl"
    driver, pipeline, _ = build(args.profile, args.renderer, blocks, frames, args.fps, args.set)
    driver.record_frames = True
    stop = threading.Event()

    def keep_talking() -> None:
        while not stop.is_set():
            if driver._queue.qsize() < 2:
                driver.say(PARAGRAPH)
            stop.wait(0.2)

    feeder = threading.Thread(target=keep_talking, daemon=True)
    written = []
    sink_write = driver.sink.write

    def keep_copy(chunk) -> None:
        sink_write(chunk)
        written.append(chunk)

    driver.sink.write = keep_copy
    recorder = server.record() if server is not None else None
    try:
        if recorder is not None:
            recorder.wait_started()
        driver.start()
        feeder.start()
        deadline = time.monotonic() + args.seconds
        while time.monotonic() < deadline and driver.error is None:
            time.sleep(0.5)
        stop.set()
        feeder.join()
        underruns, late = driver.underruns, driver.sink.late_samples
        flagged = getattr(driver.sink, "device_underflows", 0)
        compensation = driver.compensation
    finally:
        driver.close()
        pipeline.close()
        recorded = recorder.stop() if recorder is not None else np.zeros(0, np.float32)
    if driver.error is not None:
        raise driver.error
    header, block_rows = sync_report.read_jsonl(blocks)
    _, frame_rows = sync_report.read_jsonl(frames)
    result = sync_report.report(frame_rows, block_rows, header["sample_rate"])
    result.update(underruns=underruns, late_samples=late, compensation_ms=1e3 * compensation)
    result["underruns_flagged_by_host"] = flagged
    print(sync_report.format_report(result))
    print(
        f"underruns {underruns} ({flagged} flagged by the host API, {underruns - flagged} blocks without data"
        f" mid-utterance), late samples {late}, compensation {1e3 * compensation:.2f} ms"
    )
    if recorder is not None:
        check = monitor_check(
            recorded, recorder.arrivals, concat_chunks(written), block_rows, header["sample_rate"]
        )
        result["monitor"] = check
        if check:
            print(
                f"monitor check ({check['windows']} windows of recorded audio matched to the session): "
                f"monitor arrival - DAC time median {check['median_ms']:+.2f} ms, "
                f"95% spread {check['p95_abs_ms']:.2f} ms, drift {check['drift_ms_per_min']:+.3f} ms/min"
            )
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="say")
    parser.add_argument("--renderer", default="null", help="renderer.use for the run (null, window)")
    parser.add_argument("--fps", type=float, default=60.0)
    parser.add_argument("--utterances", type=int, default=10)
    parser.add_argument("--runs", type=int, default=3, help="latency runs (median over all)")
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the sync session")
    parser.add_argument("--private-pulse", action="store_true")
    parser.add_argument(
        "--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="profile override"
    )
    parser.add_argument("--hogs", type=int, default=0, help="CPU hogs spinning beside the whole run")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--keep", type=Path, help="keep the frame and block logs in this folder")
    args = parser.parse_args()
    from cpu_hogs import cpu_hogs

    with cpu_hogs(args.hogs, seconds=args.seconds + 600):
        print(f"{args.hogs} CPU hogs; load {os.getloadavg()[0]:.1f}", flush=True)
        figures = measure(args)
        print(f"load at the end {os.getloadavg()[0]:.1f}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


def measure(args: argparse.Namespace) -> dict:
    server = None
    if args.private_pulse:
        from pulse_server import PulseServer

        server = PulseServer().start()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            workdir = args.keep or Path(tmp)
            workdir.mkdir(parents=True, exist_ok=True)
            written, heard, underruns = [], [], 0
            for run in range(args.runs):
                w, h, u = latency_run(args, workdir)
                written += w
                heard += h
                underruns += u
                print(
                    f"latency run {run + 1}: say->sink median {1e3 * statistics.median(w):.1f} ms, "
                    f"say->heard median {1e3 * statistics.median(h):.1f} ms"
                    if h
                    else "",
                    flush=True,
                )
            figures = {
                "say_to_sink_median_ms": 1e3 * statistics.median(written),
                "say_to_sink_max_ms": 1e3 * max(written),
                "say_to_heard_median_ms": 1e3 * statistics.median(heard) if heard else None,
                "latency_underruns": underruns,
            }
            print(
                f"say() -> first sample in the sink: median {figures['say_to_sink_median_ms']:.1f} ms "
                f"(max {figures['say_to_sink_max_ms']:.1f}) over {len(written)} utterances; "
                f"-> heard: median {figures['say_to_heard_median_ms']:.1f} ms",
                flush=True,
            )
            fades = interrupt_run(args, workdir, server)
            figures["interrupt_to_silence_heard_median_ms"] = 1e3 * statistics.median(fades)
            print(
                f"interrupt() -> end of the {driver_fade_ms():.0f} ms fade heard: median "
                f"{1e3 * statistics.median(fades):.1f} ms (max {1e3 * max(fades):.1f}) over {len(fades)}",
                flush=True,
            )
            figures["sync"] = sync_run(args, workdir, server)
    finally:
        if server is not None:
            server.stop()
    return figures


if __name__ == "__main__":
    sys.exit(main())
