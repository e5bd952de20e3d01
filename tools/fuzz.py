"""Fuzz every reader of a received input, each case in a worker with capped memory and time.

    .venv/bin/python tools/fuzz.py --cases 2000 --seconds 120

Targets: each transcript format (the interop plugin's and the project's JSONL), WAV
reading, the marked-text parser, profiles with --set (validated as `mimika check`
does) and the WebSocket message parser. tools/fuzz_inputs.py makes the inputs.

A case is clean when the reader accepts it (within the limits of pipeline/limits.py)
or refuses it with the project's user-facing error (MimikaError, TextError for text,
ProtocolError for messages). Anything else is a failure: another
exception (a traceback) or a warning, a case past --timeout, the memory cap hit
(RLIMIT_AS in the worker), a per-case peak RSS over --rss-cap-mb, or an accepted input
beyond the limits. Each failure is saved in --out with what went wrong. The
summary gives the counts and the peak RSS per case; the exit status is 1 on any failure.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import re
import sys
import tempfile
import time
import traceback
import warnings
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(Path(__file__).resolve().parent)]

FAILURES = ("traceback", "warning", "timeout", "memory", "rss", "over_limit", "crash")
MIB = 1024 * 1024
STARTUP_SECONDS = 120.0
SAVED_PER_SIGNATURE = 3


@dataclass
class Outcome:
    kind: str
    """accepted, clean, or one of FAILURES."""
    detail: str = ""
    peak_rss: int = 0
    """The worker's peak RSS during the case (bytes; VmHWM after clear_refs)."""
    growth: int = 0
    """Peak RSS above the RSS at the start of the case (bytes)."""
    seconds: float = 0.0


# --- the worker: runs cases, one at a time, under RLIMIT_AS ----------------------------------------


class Worker:
    """What a case needs, loaded once per worker process."""

    def __init__(self, folder: Path) -> None:
        import logging

        logging.disable(logging.CRITICAL)  # plugin load warnings are not the fuzzer's business
        from mimika.pipeline.plugins import load_registry
        from mimika.pipeline.transcript import MimikaFormat

        self.folder = folder
        self.registry = load_registry()
        self.formats = {name: reg.factory for name, reg in self.registry.items["transcript_format"].items()}
        self.formats.setdefault("mimika", MimikaFormat())

    def run(self, target: str, payload: Any) -> str | None:
        """Run one case; None when accepted, else the reason an accepted input is out of bounds."""
        kind, _, name = target.partition(":")
        return getattr(self, f"_{kind}")(payload, name)

    def _file(self, payload: bytes, suffix: str) -> Path:
        path = self.folder / f"case{suffix}"
        path.write_bytes(payload)
        return path

    def _transcript(self, payload: bytes, name: str) -> str | None:
        from mimika.pipeline.limits import limits
        from mimika.pipeline.transcript import confine_audio, load_transcript

        fmt = self.formats[name]
        path = self._file(payload, fmt.extensions[0])
        transcript = load_transcript(path, self.formats, name)
        confine_audio(transcript, path)
        end, cap = transcript.end_time(), limits()
        if not (end == end and end <= cap.max_media_seconds) or len(transcript.events) > cap.max_events:
            return f"accepted {len(transcript.events)} events ending at {end!r} s"
        return None

    def _wav(self, payload: bytes, name: str) -> str | None:
        import numpy as np

        from mimika.pipeline.audio import read_wav
        from mimika.pipeline.limits import limits

        samples, rate = read_wav(self._file(payload, ".wav"))
        if not (np.all(np.isfinite(samples)) and np.all(np.abs(samples) <= 1.0)):
            return "samples outside [-1, 1] or not finite"
        if len(samples) / rate > limits().max_media_seconds:
            return f"accepted {len(samples) / rate:g} s"
        return None

    def _text(self, payload: str, name: str) -> str | None:
        from mimika.pipeline.text import parse_marked_text

        parse_marked_text(payload)
        return None

    def _profile(self, payload: tuple[bytes, list[str]], name: str) -> str | None:
        from mimika.pipeline.cli.catalog import check_live_sections
        from mimika.pipeline.profile import load_profile

        document, overrides = payload
        path = self._file(document, ".yaml")
        check_live_sections(load_profile(str(path), self.registry, overrides), self.registry)
        return None

    def _selftest(self, payload: Any, name: str) -> str | None:
        """Cases that must come out as failures, for tests/test_fuzz.py to check the harness."""
        if name == "hang":
            time.sleep(3600)
        if name == "allocate":
            return None if len(bytearray(payload)) == payload else "short"
        if name == "grow":
            block = b"x" * payload  # written, so every page counts in RSS
            return None if len(block) == payload else "short"
        raise KeyError(name)

    def _message(self, payload: str | bytes, name: str) -> str | None:
        from mimika.plugins.assistant.protocol import Limits, parse_message

        parse_message(payload, Limits())
        return None


def clean_errors(target: str) -> tuple[type[BaseException], ...]:
    """The user-facing errors of a target: what a refusal may raise."""
    from mimika.pipeline.errors import MimikaError

    if target == "text":
        from mimika.pipeline.text import TextError

        return (MimikaError, TextError)
    if target == "message":
        from mimika.plugins.assistant.protocol import ProtocolError

        return (ProtocolError,)
    return (MimikaError,)


def rss() -> tuple[int, int]:
    """(current RSS, peak RSS since the last reset) in bytes, from /proc/self/status."""
    values = {}
    with open("/proc/self/status") as status:
        for line in status:
            key, _, rest = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                values[key] = int(rest.split()[0]) * 1024
    return values["VmRSS"], values["VmHWM"]


def reset_peak_rss() -> None:
    """Linux: writing 5 to clear_refs sets VmHWM back to the current RSS."""
    try:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")
    except OSError:
        pass


def worker_main(connection: Any, memory_cap: int) -> None:
    """Loop: receive (target, payload), run it, send back an Outcome; None ends the loop."""
    import resource

    with tempfile.TemporaryDirectory(prefix="mimika-fuzz-") as folder:
        os.chdir(folder)
        worker = Worker(Path(folder))
        cap = vm_size() + memory_cap
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        warnings.simplefilter("error")  # a warning a case prints reaches the user's terminal too
        connection.send("ready")
        while (message := connection.recv()) is not None:
            connection.send(run_case(worker, *message))


def vm_size() -> int:
    """The worker's address space once everything is imported (bytes)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    raise OSError("no VmSize in /proc/self/status")


def run_case(worker: Worker, target: str, payload: Any) -> Outcome:
    clean = clean_errors(target.partition(":")[0])
    reset_peak_rss()
    start_rss, _ = rss()
    started = time.perf_counter()
    try:
        problem = worker.run(target, payload)
        outcome = Outcome("over_limit", problem) if problem else Outcome("accepted")
    except MemoryError:
        outcome = Outcome("memory", traceback.format_exc(limit=-8))
    except clean as exc:
        outcome = Outcome("clean", str(exc))  # the CLI prints it on one line (errors.one_line)
    except Warning:
        outcome = Outcome("warning", traceback.format_exc(limit=-6))
    except Exception:  # anything else is what the fuzzer is looking for
        outcome = Outcome("traceback", traceback.format_exc(limit=-12))
    outcome.seconds = time.perf_counter() - started
    _, peak = rss()
    outcome.peak_rss, outcome.growth = peak, max(0, peak - start_rss)
    return outcome


# --- the driver: generates cases, hands them to a worker, keeps the score ------------------------


class Pool:
    """One worker process at a time; a new one after a timeout or a crash."""

    def __init__(self, memory_cap: int) -> None:
        self.context = multiprocessing.get_context("spawn")
        self.memory_cap = memory_cap
        self.process: Any = None
        self.connection: Any = None

    def _start(self) -> None:
        parent, child = self.context.Pipe()
        environment = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}  # no thread stacks per core
        saved = {key: os.environ.get(key) for key in environment}
        os.environ.update(environment)
        try:
            self.process = self.context.Process(
                target=worker_main, args=(child, self.memory_cap), daemon=True
            )
            self.process.start()
        finally:
            for key, value in saved.items():
                os.environ.pop(key) if value is None else os.environ.__setitem__(key, value)
        child.close()
        self.connection = parent
        if not (parent.poll(STARTUP_SECONDS) and parent.recv() == "ready"):
            raise RuntimeError(f"the fuzz worker did not start within {STARTUP_SECONDS} s")

    def run(self, target: str, payload: Any, timeout: float) -> Outcome:
        if self.process is None or not self.process.is_alive():
            self._start()
        started = time.perf_counter()
        self.connection.send((target, payload))
        if self.connection.poll(timeout):
            try:
                return self.connection.recv()
            except EOFError:
                pass
        else:
            self.stop(kill=True)
            return Outcome(
                "timeout", f"no answer within {timeout:g} s", seconds=time.perf_counter() - started
            )
        code = self.process.exitcode if self.process is not None else None
        self.stop(kill=True)
        return Outcome("crash", f"the worker died (exit {code})", seconds=time.perf_counter() - started)

    def stop(self, kill: bool = False) -> None:
        if self.process is None:
            return
        if kill:
            self.process.kill()
        else:
            try:
                self.connection.send(None)
            except OSError:
                self.process.kill()
        self.process.join(10)
        self.process = None


@dataclass
class Score:
    counts: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    peak_rss: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    growth: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    slowest: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    failures: int = 0

    def add(self, target: str, outcome: Outcome) -> None:
        self.counts[target][outcome.kind] += 1
        self.peak_rss[target] = max(self.peak_rss[target], outcome.peak_rss)
        self.growth[target] = max(self.growth[target], outcome.growth)
        self.slowest[target] = max(self.slowest[target], outcome.seconds)
        self.failures += outcome.kind in FAILURES


def save_failure(folder: Path, number: int, target: str, payload: Any, outcome: Outcome) -> Path:
    """The input as the reader got it, and what went wrong beside it."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / f"{number:04d}-{target.replace(':', '-')}-{outcome.kind}"
    if isinstance(payload, tuple):  # a profile: the YAML and its --set items
        stem.with_suffix(".yaml").write_bytes(payload[0])
        Path(f"{stem}.set.json").write_text(json.dumps(payload[1], ensure_ascii=True))
    elif isinstance(payload, bytes):
        stem.with_suffix(".bin").write_bytes(payload)
    else:
        stem.with_suffix(".txt").write_bytes(payload.encode("utf-8", "surrogatepass"))
    Path(f"{stem}.why.txt").write_text(
        f"{target}: {outcome.kind} after {outcome.seconds:.2f} s\n{outcome.detail}\n"
    )
    return stem


def targets() -> dict[str, Any]:
    """Each target's strategy (tools/fuzz_inputs.py)."""
    import fuzz_inputs as inputs

    from mimika.plugins.interop.formats import builtin_formats

    found: dict[str, Any] = {
        f"transcript:{name}": inputs.transcript_inputs(name) for name in builtin_formats()
    }
    found["transcript:mimika"] = inputs.transcript_inputs("mimika")
    found["wav"] = inputs.wav_inputs()
    found["text"] = inputs.marked_texts()
    found["profile"] = inputs.profile_inputs()
    found["message"] = inputs.messages()
    return found


@dataclass(frozen=True)
class Case:
    """One generated input; its repr is short (hypothesis prints every example's repr)."""

    target: str
    payload: Any

    def __repr__(self) -> str:
        return f"Case({self.target}, {type(self.payload).__name__})"


class BudgetSpent(Exception):
    """Raised inside the hypothesis test to stop generating."""


def fuzz(args: argparse.Namespace) -> Score:
    from hypothesis import HealthCheck, Phase, Verbosity, given, seed, settings
    from hypothesis import strategies as st

    strategies = targets()
    chosen = [t for t in strategies if not args.only or any(t.startswith(o) for o in args.only.split(","))]
    score, pool = Score(), Pool(args.memory_mb * MIB)
    deadline = time.monotonic() + args.seconds
    cases = [0]
    seen: Counter = Counter()

    @seed(args.seed)
    @settings(
        max_examples=args.cases,
        deadline=None,
        database=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
        verbosity=Verbosity.quiet,
    )
    @given(st.sampled_from(chosen).flatmap(lambda t: strategies[t].map(lambda payload: Case(t, payload))))
    def one_case(case: Case) -> None:
        if time.monotonic() > deadline or cases[0] >= args.cases:
            raise BudgetSpent
        target, payload = case.target, case.payload
        cases[0] += 1
        outcome = pool.run(target, payload, args.timeout)
        if outcome.kind not in FAILURES and outcome.growth > args.rss_cap_mb * MIB:
            outcome = Outcome("rss", f"peak RSS grew {outcome.growth / MIB:.0f} MiB", outcome.peak_rss,
                              outcome.growth, outcome.seconds)  # fmt: skip
        score.add(target, outcome)
        if outcome.kind in FAILURES:
            last = (outcome.detail.strip().splitlines() or [""])[-1][:200]
            signature = (target, outcome.kind, re.sub(r"[\d'\"]+", "", last)[:80])
            seen[signature] += 1
            if seen[signature] <= SAVED_PER_SIGNATURE:  # the same failure again: counted, not saved
                where = save_failure(args.out, score.failures, target, payload, outcome)
                print(f"FAIL {target} {outcome.kind}: {last} -> {where}", flush=True)

    try:
        one_case()
    except BudgetSpent:
        pass
    except Exception:  # the generator itself failed: a bug in tools/fuzz_inputs.py
        traceback.print_exc()
        score.failures += 1
    finally:
        pool.stop()
    return score


def print_summary(score: Score, seconds: float, args: argparse.Namespace) -> None:
    total: Counter = Counter()
    print(f"\n{'target':<26}{'cases':>7}{'clean':>7}{'accept':>7}{'trace':>7}{'tmout':>7}{'mem':>5}"
          f"{'other':>6}{'peak MiB':>9}{'grow MiB':>9}{'slowest':>8}")  # fmt: skip
    for target in sorted(score.counts):
        c = score.counts[target]
        total.update(c)
        other = sum(c[k] for k in ("warning", "rss", "over_limit", "crash"))
        print(f"{target:<26}{sum(c.values()):>7}{c['clean']:>7}{c['accepted']:>7}{c['traceback']:>7}"
              f"{c['timeout']:>7}{c['memory']:>5}{other:>6}{score.peak_rss[target] / MIB:>9.0f}"
              f"{score.growth[target] / MIB:>9.0f}{score.slowest[target]:>7.2f}s")  # fmt: skip
    peak = max(score.peak_rss.values(), default=0) / MIB
    growth = max(score.growth.values(), default=0) / MIB
    print(
        f"\nfuzz: {sum(total.values())} cases in {seconds:.0f} s (seed {args.seed}): "
        f"{total['clean']} clean errors, {total['accepted']} accepted, {total['traceback']} tracebacks, "
        f"{total['timeout']} timeouts, {total['memory']} memory-cap hits, "
        f"{sum(total[k] for k in ('warning', 'rss', 'over_limit', 'crash'))} other failures; "
        f"peak RSS per case {peak:.0f} MiB (at most {growth:.0f} MiB above the worker's idle; cap "
        f"{args.rss_cap_mb} MiB, address space capped at +{args.memory_mb} MiB)"
    )


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=2000, help="stop after this many cases")
    parser.add_argument("--seconds", type=float, default=120.0, help="stop after this long")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds one case may take")
    parser.add_argument(
        "--memory-mb", type=int, default=1024, help="address space a case may add (RLIMIT_AS)"
    )
    parser.add_argument("--rss-cap-mb", type=int, default=256, help="peak RSS a case may add")
    parser.add_argument("--seed", type=int, default=int(time.time()) % 100000, help="hypothesis seed")
    parser.add_argument("--only", default="", help="comma-separated target prefixes (e.g. transcript,wav)")
    parser.add_argument("--out", type=Path, default=Path("fuzz-failures"), help="where failing inputs go")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    started = time.monotonic()
    score = fuzz(args)
    print_summary(score, time.monotonic() - started, args)
    return 1 if score.failures else 0


if __name__ == "__main__":
    sys.exit(main())
