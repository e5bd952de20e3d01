"""Memory of `mimika serve` under a say/interrupt storm, and after it.

    python tools/bench_storm.py                       # 180 s at 200 messages/s, then 30 s idle
    python tools/bench_storm.py --seconds 20 --idle 10

Starts a real `mimika serve` (assistant-headless: null renderer, null sink; real espeak-ng
and the live driver) and drives it with one WebSocket client sending `say` and
`interrupt` messages at a steady rate (every `--interrupt-every`-th message is an
interrupt), reading everything the server sends back. It reads the server's RSS from
/proc/PID/status: at the start (after connecting), its peak during the storm, and at
the end of the idle period. The goal: back within 20 MB of the start (issue 12).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import signal
import subprocess
import time
from pathlib import Path

import websockets
from bench_assistant import start_server  # tools/ is this script's folder

ROOT = Path(__file__).resolve().parents[1]
TEXTS = [
    "Hello! Nice to see you.",
    "[joy 50%] The weather is lovely today.",
    'What shall we talk about? <break time="300ms"/> Anything you like.',
    "[surprise] Oh! I did not expect that.",
]
GOAL_MB = 20.0


def rss_mb(pid: int) -> float:
    """Resident set size of `pid` in MB (VmRSS, which /proc reports in kB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for process {pid}")


class Watch:
    """Samples the server's RSS on a timer while the storm runs."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.peak = 0.0
        self.samples: list[tuple[float, float]] = []

    def read(self) -> float:
        value = rss_mb(self.pid)
        self.peak = max(self.peak, value)
        self.samples.append((time.monotonic(), value))
        return value

    async def run(self, every: float) -> None:
        while True:
            self.read()
            await asyncio.sleep(every)


async def receive(
    connection, counts: collections.Counter, sent_at: dict[int, float], lags: list[float]
) -> None:
    """Read every server message (a client that does not read is dropped by the server);
    a `say`'s answer (queued or error, with its ref) tells how far behind the server is."""
    async for raw in connection:
        event = json.loads(raw)
        kind = event["type"]
        counts[kind if kind != "error" else f"error:{event['code']}"] += 1
        ref = event.get("ref")
        if isinstance(ref, int) and ref in sent_at:
            lags.append(time.monotonic() - sent_at.pop(ref))


async def storm(url: str, pid: int, args: argparse.Namespace) -> dict[str, float]:
    watch = Watch(pid)
    counts: collections.Counter = collections.Counter()
    sent_at: dict[int, float] = {}
    lags: list[float] = []
    async with websockets.connect(url, max_queue=None) as connection:
        await connection.recv()  # ready
        await asyncio.sleep(2.0)  # the server settles (warm-up, first frames)
        start = watch.read()
        reader = asyncio.create_task(receive(connection, counts, sent_at, lags))
        sampler = asyncio.create_task(watch.run(0.5))
        began = time.monotonic()
        sent = 0
        period = 1.0 / args.rate
        while time.monotonic() - began < args.seconds:
            if sent % args.interrupt_every == args.interrupt_every - 1:
                message = {"type": "interrupt"}
            else:
                message = {"type": "say", "text": TEXTS[sent % len(TEXTS)], "ref": sent}
                sent_at[sent] = time.monotonic()
            await connection.send(json.dumps(message))
            sent += 1
            if sent % (10 * args.rate) == 0:
                print(
                    f"  {time.monotonic() - began:5.0f} s: {sent} sent, RSS {watch.read():.0f} MB", flush=True
                )
            delay = began + sent * period - time.monotonic()
            await asyncio.sleep(max(0.0, delay))
        stormed = time.monotonic() - began
        peak = max(watch.peak, watch.read())
        await connection.send(json.dumps({"type": "interrupt"}))
        await asyncio.sleep(args.idle)
        after = watch.read()
        sampler.cancel()
        reader.cancel()
    print(f"messages sent: {sent} in {stormed:.1f} s ({sent / stormed:.0f}/s); received: {dict(counts)}")
    if lags:
        lags.sort()
        print(
            f"say answered after: median {1e3 * lags[len(lags) // 2]:.1f} ms, "
            f"p99 {1e3 * lags[int(0.99 * (len(lags) - 1))]:.1f} ms, max {1e3 * lags[-1]:.1f} ms; "
            f"{len(sent_at)} unanswered"
        )
    return {"start": start, "peak": peak, "after_idle": after}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="assistant-headless")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--seconds", type=float, default=180.0, help="length of the storm")
    parser.add_argument("--rate", type=int, default=200, help="messages per second")
    parser.add_argument("--interrupt-every", type=int, default=2, help="every Nth message is an interrupt")
    parser.add_argument("--idle", type=float, default=30.0, help="seconds idle after the storm")
    args = parser.parse_args()
    process, url = start_server(args.profile, args.overrides)
    try:
        figures = asyncio.run(storm(url, process.pid, args))
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
    growth = figures["after_idle"] - figures["start"]
    print(
        f"RSS: start {figures['start']:.1f} MB, peak {figures['peak']:.1f} MB, "
        f"after {args.idle:.0f} s idle {figures['after_idle']:.1f} MB ({growth:+.1f} MB; "
        f"goal within {GOAL_MB:.0f} MB: {'met' if growth <= GOAL_MB else 'NOT met'})"
    )
    print(f"server exit code {process.returncode}")


if __name__ == "__main__":
    main()
