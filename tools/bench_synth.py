"""Speech synthesis benchmarks: latency, speed, memory on a long text, and timing accuracy.

    .venv/bin/python tools/bench_synth.py              # everything (about half a minute)
    .venv/bin/python tools/bench_synth.py --runs 9     # more runs per median
    .venv/bin/python tools/bench_synth.py --accuracy-only
    .venv/bin/python tools/bench_synth.py --piper-only   # Piper and espeak side by side

Figures are medians of several runs. The long-text memory figure runs in a
subprocess of its own so that its peak RSS is not the rest of the benchmark's.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mimika.pipeline.events import AudioChunk, Phoneme  # noqa: E402
from mimika.plugins.espeak.synth import EspeakSynthesizer  # noqa: E402

SENTENCE_12 = "The quick brown fox jumps over the lazy dog near the old barn."
PARAGRAPH = (
    "It was a bright cold day in April, and the clocks were striking thirteen. "
    "Winston Smith, his chin nuzzled into his breast in an effort to escape the vile wind, "
    "slipped quickly through the glass doors of Victory Mansions, though not quickly enough "
    "to prevent a swirl of gritty dust from entering along with him. The hallway smelt of "
    "boiled cabbage and old rag mats. At one end of it a coloured poster, too large for "
    "indoor display, had been tacked to the wall."
)
ACCURACY_TEXTS = (
    "The quick brown fox jumps over the lazy dog.",
    "Hello there, how are you doing today?",
    "She sells sea shells by the sea shore, and the shells she sells are surely seashells.",
    "It was the best of times, it was the worst of times.",
    "Please call Stella and ask her to bring these things with her from the store.",
    "A long time ago, in a galaxy far, far away, a small ship drifted quietly past the moon.",
    "Nobody expected the meeting to end so soon; everyone left before noon.",
    "My grandmother grows tomatoes, beans and peppers in her little garden.",
)


def first_chunk_ms(synth, text: str, runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        stream = synth.synthesize(text)
        first = next(item for item in stream if isinstance(item, AudioChunk))
        times.append((time.perf_counter() - start) * 1000.0)
        assert first.start_sample == 0
        for _item in stream:  # finish, so the next run starts from an idle engine
            pass
    return statistics.median(times)


def real_time_factor(synth, text: str, runs: int) -> tuple[float, float]:
    factors, seconds = [], 0.0
    for _ in range(runs):
        start = time.perf_counter()
        samples = sum(len(item.samples) for item in synth.synthesize(text) if isinstance(item, AudioChunk))
        wall = time.perf_counter() - start
        seconds = samples / synth.sample_rate
        factors.append(seconds / wall)
    return statistics.median(factors), seconds


def rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def stream_long_text(chars: int) -> dict:
    """Run in a subprocess: stream `chars` characters, sampling RSS as the audio comes."""
    synth = EspeakSynthesizer(EspeakSynthesizer.Config(max_chars=max(chars, 1)))
    text = (PARAGRAPH + " ") * (chars // (len(PARAGRAPH) + 1) + 1)
    text = text[:chars]
    before = rss_mb()
    start = time.perf_counter()
    first = None
    samples, events, trace = 0, 0, []
    for i, item in enumerate(synth.synthesize(text)):
        if isinstance(item, AudioChunk):
            if first is None:
                first = time.perf_counter() - start
            samples += len(item.samples)
        else:
            events += 1
        if i % 2000 == 0:
            trace.append(round(rss_mb(), 1))
    wall = time.perf_counter() - start
    return {
        "chars": len(text),
        "audio_s": samples / synth.sample_rate,
        "wall_s": wall,
        "first_chunk_ms": (first or 0) * 1000,
        "events": events,
        "rss_before_mb": round(before, 1),
        "rss_trace_mb": trace,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def accuracy(note: str) -> None:
    from mimika.plugins.pyttsx3_tts.accuracy import boundary_errors
    from mimika.plugins.pyttsx3_tts.align import DEFAULT_MODEL, DurationModel
    from mimika.plugins.pyttsx3_tts.synth import Pyttsx3Synthesizer

    exact = EspeakSynthesizer(EspeakSynthesizer.Config(voice="en-us", rate=175))
    estimated = Pyttsx3Synthesizer(Pyttsx3Synthesizer.Config(voice="en-us", rate=175))
    references = {t: [e for e in exact.synthesize(t) if isinstance(e, Phoneme)] for t in ACCURACY_TEXTS}
    plain = DurationModel({}, 1.0, 1.0)
    variants = {
        "adapter: pauses + class durations + pre-pause stretch + energy snap": (DEFAULT_MODEL, True, True),
        "  without energy snap": (DEFAULT_MODEL, False, True),
        "  pauses + class durations only": (plain, False, True),
        "  baseline: class durations spread over the whole speech": (plain, False, False),
    }
    print(f"\npyttsx3 timing estimate vs espeak's exact events, {len(ACCURACY_TEXTS)} sentences {note}")
    medians = []
    for name, (model, snap, pauses) in variants.items():
        estimated.durations, estimated.snap, estimated.clause_pauses = model, snap, pauses
        errors = []
        for text in ACCURACY_TEXTS:
            guess = [e for e in estimated.synthesize(text) if isinstance(e, Phoneme)]
            errors.extend(boundary_errors(guess, references[text]))
        errors_ms = np.asarray(errors) * 1000.0
        medians.append(float(np.median(errors_ms)))
        print(
            f"  {name:<68} median {np.median(errors_ms):5.1f} ms"
            f"   p95 {np.percentile(errors_ms, 95):6.1f} ms   ({len(errors_ms)} matched phonemes)"
        )
    estimated.durations, estimated.snap, estimated.clause_pauses = DEFAULT_MODEL, True, True
    print(f"  median error, baseline / adapter: {medians[-1] / medians[0]:.2f}x")
    rtf, seconds = real_time_factor(estimated, PARAGRAPH, 3)
    print(f"  pyttsx3 synthesis speed: {rtf:.1f}x real time ({seconds:.1f} s of audio; sentence at a time)")
    print(f"  pyttsx3 first chunk, 12-word sentence: {first_chunk_ms(estimated, SENTENCE_12, 5):.1f} ms")


def piper_side_by_side(runs: int) -> None:
    """Piper's voice against espeak in this run: load, first chunk, speed, timing against DTW."""
    import difflib

    from mimika.pipeline.api import BuildContext, MarkedText, concat_chunks, visemes
    from mimika.plugins.piper.synth import PiperSynthesizer

    start = time.perf_counter()
    piper = PiperSynthesizer()
    load = time.perf_counter() - start
    espeak = EspeakSynthesizer(EspeakSynthesizer.Config(voice="en-us", rate=175))
    print(f"\npiper ({piper.config.voice}) beside espeak, {os.cpu_count()} CPUs, medians of {runs} runs")
    print(f"  piper voice load (duration model cached): {load * 1000:.0f} ms")
    for name, synth in (("piper", piper), ("espeak", espeak)):
        ms = first_chunk_ms(synth, SENTENCE_12, runs)
        rtf, seconds = real_time_factor(synth, PARAGRAPH, runs)
        print(
            f"  {name:<7} first audio chunk {ms:6.1f} ms   speed {rtf:5.1f}x real time ({seconds:.1f} s of audio)"
        )
    aligner = BuildContext().capability("aligner", "espeak-dtw")
    offsets, exact = [], 0
    for text in ACCURACY_TEXTS:
        items = list(piper.synthesize(text))
        audio = concat_chunks([i for i in items if isinstance(i, AudioChunk)])
        own = [i for i in items if isinstance(i, Phoneme)]
        exact += round(own[-1].end * piper.sample_rate) == len(audio)
        own = [p for p in own if p.symbol != "_"]
        found = aligner(audio, piper.sample_rate, MarkedText.plain(text), "en-us")
        theirs = [e for e in found.events if isinstance(e, Phoneme) and not e.symbol.startswith("_")]

        def shape(p: Phoneme) -> str:
            shown = visemes.phoneme_to_visemes(p.symbol, p.alphabet)
            return shown[0] if shown else "sil"

        blocks = difflib.SequenceMatcher(
            None, [shape(p) for p in own], [shape(p) for p in theirs], autojunk=False
        )
        for i, j, n in blocks.get_matching_blocks():
            offsets += [abs(own[i + k].start - theirs[j + k].start) * 1000 for k in range(n)]
    print(f"  phoneme durations sum to the audio, to the sample: {exact} of {len(ACCURACY_TEXTS)} texts")
    print(
        f"  espeak+DTW on piper's audio vs piper's own phoneme starts: median {np.median(offsets):.1f} ms, "
        f"p90 {np.percentile(offsets, 90):.1f} ms ({len(offsets)} phonemes paired by viseme; goal median <= 20)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--chars", type=int, default=100_000)
    parser.add_argument("--stream-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--accuracy-only", action="store_true", help="only the pyttsx3 timing accuracy")
    parser.add_argument("--piper-only", action="store_true", help="only Piper beside espeak")
    args = parser.parse_args()
    if args.piper_only:
        piper_side_by_side(args.runs)
        return
    if args.accuracy_only:
        accuracy("(rate 175)")
        return
    if args.stream_only:
        print(json.dumps(stream_long_text(args.chars)))
        return

    synth = EspeakSynthesizer(EspeakSynthesizer.Config(voice="en-us", rate=175))
    library = synth.engine.library_path
    print(f"espeak synthesizer ({library}), {os.cpu_count()} CPUs (shared), medians of {args.runs} runs")
    ms = first_chunk_ms(synth, SENTENCE_12, args.runs)
    print(f"  time to first audio chunk, 12-word sentence: {ms:.1f} ms   (target <= 30 ms)")
    rtf, seconds = real_time_factor(synth, PARAGRAPH, args.runs)
    print(f"  synthesis speed: {rtf:.0f}x real time on {seconds:.1f} s of audio   (target >= 20x)")

    out = subprocess.run(
        [sys.executable, __file__, "--stream-only", "--chars", str(args.chars)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    long = json.loads(out.stdout.strip().splitlines()[-1])
    trace = long["rss_trace_mb"]
    print(
        f"  {long['chars']:,}-character text: {long['audio_s'] / 60:.1f} min of audio in "
        f"{long['wall_s']:.1f} s ({long['audio_s'] / long['wall_s']:.0f}x), "
        f"first chunk after {long['first_chunk_ms']:.0f} ms"
    )
    print(
        f"    RSS before {long['rss_before_mb']} MB; while streaming min {min(trace)} / max {max(trace)} MB "
        f"over {len(trace)} samples; peak RSS {long['peak_rss_mb']:.1f} MB"
    )
    accuracy(f"(rate 175; pyttsx3 drives the system libespeak-ng {_system_version()})")
    piper_side_by_side(args.runs)


def _system_version() -> str:
    import ctypes.util

    name = ctypes.util.find_library("espeak-ng")
    return name or "(none)"


if __name__ == "__main__":
    main()
