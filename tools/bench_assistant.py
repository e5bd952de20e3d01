"""Latency of the assistant: from a `say` message to the first audio sample at the sink.

    python tools/bench_assistant.py                      # assistant-headless (null sink)
    python tools/bench_assistant.py --private-pulse      # the pulse sink into a private PulseAudio

Runs `mimika serve` in a subprocess and drives it with a real websockets client on
127.0.0.1. Each utterance is said while the face is idle, and these are timed (all on
the machine's one monotonic clock, which the server reports in its events):
- say -> sink: the client sends `say` ... its first sample is written to the sink;
- say() -> sink: the same inside the server, from Assistant.say() (the API's figure);
- say -> heard: ... the sink's clock reaches that first sample;
- word lateness: a word's `word` event reaches the client this long after the
  audio clock reached the word.
Median and 95th percentile over all utterances of all runs; ratio of the WebSocket
path to the API path.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import websockets

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests")]

TEXTS = [
    "Hello! Nice to see you.",
    "[joy 50%] The weather is lovely today.",
    "What shall we talk about?",
    "I can answer in a moment.",
]


def start_server(profile: str, overrides: list[str]) -> tuple[subprocess.Popen, str]:
    command = [sys.executable, "-m", "mimika.pipeline", "serve", "-p", profile, "--port", "0"]
    for item in overrides:
        command += ["--set", item]
    process = subprocess.Popen(
        command, cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True
    )
    lines = []
    while True:
        line = process.stderr.readline()
        if not line:
            raise SystemExit("server did not start:\n" + "".join(lines))
        lines.append(line)
        found = re.search(r"listening on (ws://\S+)", line)
        if found:
            return process, found.group(1)


async def session(url: str, utterances: int, pause: float, verbose: bool) -> dict[str, list[float]]:
    figures: dict[str, list[float]] = {
        "ws_to_sink": [],
        "api_to_sink": [],
        "ws_to_heard": [],
        "word_late": [],
    }
    async with websockets.connect(url) as connection:
        await connection.recv()  # ready
        for index in range(utterances):
            text = TEXTS[index % len(TEXTS)]
            sent = time.monotonic()
            await connection.send(json.dumps({"type": "say", "text": text}))
            queued = started = None
            while True:
                event = json.loads(await asyncio.wait_for(connection.recv(), 30))
                arrived = time.monotonic()
                if event["type"] == "queued":
                    queued = event
                elif event["type"] == "started":
                    started = event
                elif event["type"] == "word":
                    late = event["clock"] - event["time"] + arrived - event["mono"]
                    figures["word_late"].append(late)
                    if late > 0.030:
                        print(f"  late word {event['text']!r} (utterance {event['id']}): {1e3 * late:.1f} ms")
                elif event["type"] == "finished" and queued and event["id"] == queued["id"]:
                    break
                elif event["type"] == "error":
                    raise SystemExit(f"server error: {event}")
            assert queued is not None and started is not None
            figures["ws_to_sink"].append(started["first_sample_mono"] - sent)
            figures["api_to_sink"].append(started["latency"])
            figures["ws_to_heard"].append(started["time"] - queued["clock"] + queued["mono"] - sent)
            if verbose:
                print(
                    f"  utterance {index + 1}: say->sink {1e3 * figures['ws_to_sink'][-1]:.1f} ms, "
                    f"say->heard {1e3 * figures['ws_to_heard'][-1]:.1f} ms"
                )
            await asyncio.sleep(pause)
    return figures


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    k = (len(ordered) - 1) * q
    low, high = int(k), min(int(k) + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (k - low)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", help="default: assistant-headless, or assistant with --private-pulse")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--utterances", type=int, default=20, help="per run")
    parser.add_argument("--runs", type=int, default=3, help="server processes, one after another")
    parser.add_argument("--pause", type=float, default=0.3, help="idle seconds between utterances")
    parser.add_argument(
        "--private-pulse", action="store_true", help="the profile's real sink, a private server"
    )
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("-v", "--verbose", action="store_true", help="print each utterance")
    args = parser.parse_args()
    overrides = list(args.overrides)
    profile = args.profile or ("assistant" if args.private_pulse else "assistant-headless")
    pulse = None
    if args.private_pulse:
        from pulse_server import PulseServer

        pulse = PulseServer().start()
        if profile == "assistant":
            overrides = ["renderer.use=null", *overrides]  # sound, but no display needed
    all_figures: dict[str, list[float]] = {}
    try:
        for run in range(args.runs):
            process, url = start_server(profile, overrides)
            try:
                figures = asyncio.run(session(url, args.utterances, args.pause, args.verbose))
            finally:
                process.send_signal(signal.SIGTERM)
                process.wait(timeout=20)
            print(
                f"run {run + 1}: say->sink median {1e3 * statistics.median(figures['ws_to_sink']):.1f} ms, "
                f"word lateness median {1e3 * statistics.median(figures['word_late']):.1f} ms",
                flush=True,
            )
            for key, values in figures.items():
                all_figures.setdefault(key, []).extend(values)
    finally:
        if pulse is not None:
            pulse.stop()
    summary = {}
    labels = {
        "ws_to_sink": "say message -> first sample at the sink",
        "api_to_sink": "Assistant.say() -> first sample at the sink",
        "ws_to_heard": "say message -> clock reaches the first sample",
        "word_late": "word event lateness at the client",
    }
    n = len(all_figures["ws_to_sink"])
    print(f"\nprofile {profile} {' '.join(overrides)}; {n} utterances said while idle, {args.runs} runs")
    for key, label in labels.items():
        values = all_figures[key]
        median, p95 = statistics.median(values), percentile(values, 0.95)
        summary[key] = {
            "median_ms": 1e3 * median,
            "p95_ms": 1e3 * p95,
            "max_ms": 1e3 * max(values),
            "n": len(values),
        }
        print(
            f"{label:<48} median {1e3 * median:7.1f} ms   p95 {1e3 * p95:7.1f} ms   "
            f"max {1e3 * max(values):7.1f} ms"
        )
    ratio = statistics.median(all_figures["ws_to_sink"]) / statistics.median(all_figures["api_to_sink"])
    summary["ws_over_api_median_ratio"] = ratio
    print(f"WebSocket path / API path (medians): {ratio:.2f}x")
    if args.json:
        args.json.write_text(json.dumps({"profile": profile, "overrides": overrides, **summary}, indent=2))


if __name__ == "__main__":
    main()
