"""The main job end to end: marked text -> MP4 with the default profile, as `mimika render` runs it.

Prints the median wall time of several runs, the phase split (synthesize, map, render+encode)
and the real-time factor (seconds of speech per second of wall time). The issue's bar:
60 s of speech at 640x640, 30 fps, H.264 in <= 20 s (>= 3x real time).

    .venv/bin/python tools/bench_main_job.py                      # ~60 s of speech, 3 runs
    .venv/bin/python tools/bench_main_job.py --set animator.tessellation=80
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from mimika.pipeline.runner import build_pipeline, run_offline
from mimika.pipeline.text import parse_marked_text

PARAGRAPH = (
    "Hello! [joy 60%] It is good to see you again. I have been reading about the old mills by the river, "
    "and how the people there built boats from the timber. [surprise 50%] Did you know that some of them "
    "still float? [neutral] Most were painted blue, with a white stripe along the side, and each family "
    "kept its own mark on the bow. [sadness 40%] The last of the builders retired many years ago. "
)


def speech_text(seconds: float) -> str:
    """Enough repetitions of the paragraph for about `seconds` of speech at espeak's default rate."""
    per_paragraph = 19.6  # seconds, measured with the default voice at rate 170
    return PARAGRAPH * max(1, round(seconds / per_paragraph))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=60.0, help="about this much speech")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--profile", default="default")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    args = parser.parse_args()
    text = parse_marked_text(speech_text(args.seconds))
    walls, results = [], []
    with tempfile.TemporaryDirectory() as folder:
        for run in range(args.runs):
            output = Path(folder) / f"bench{run}.mp4"
            pipeline = build_pipeline(args.profile, [*args.overrides, f"renderer.path={output}"])
            started = time.perf_counter()
            try:
                result = run_offline(pipeline, text)
            finally:
                pipeline.close()
            walls.append(time.perf_counter() - started)
            results.append(result)
            split = "  ".join(f"{k} {v:.2f} s" for k, v in result.seconds.items())
            print(f"run {run + 1}: {walls[-1]:.2f} s for {result.duration:.1f} s of speech ({split})")
    wall = statistics.median(walls)
    duration = results[0].duration
    print(f"median {wall:.2f} s for {duration:.1f} s of speech, {results[0].frames} frames: "
          f"{duration / wall:.2f}x real time, {1000 * wall / results[0].frames:.1f} ms per frame")  # fmt: skip


if __name__ == "__main__":
    main()
