"""Interop figures: how long the readers take on an hour of speech, and the CSV export.

    python tools/bench_interop.py            # median of 5 runs each
    python tools/bench_interop.py --runs 9 --minutes 30

An hour of speech is about 43,000 visemes (12 a second) or phonemes. Each reader
reads a file of that length written by this plugin's own writer (so the files are
valid and typical); the CSV export samples a FaceTrack of 28 channels at 30 fps.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mimika.pipeline import visemes as sets  # noqa: E402
from mimika.pipeline.channels import ALL_CHANNELS  # noqa: E402
from mimika.pipeline.events import Emotion, Phoneme, Sentence, Viseme, Word  # noqa: E402
from mimika.pipeline.track import FaceTrack  # noqa: E402
from mimika.pipeline.transcript import Transcript  # noqa: E402
from mimika.plugins.interop import builtin_formats, write_channel_csv  # noqa: E402
from mimika.plugins.interop.common import words_text  # noqa: E402

ARPABET = ["AA1", "AE0", "B", "CH", "D", "DH", "EH2", "ER0", "F", "HH", "IY1", "K", "L", "M", "N", "OW1", "S"]


def speech(seconds: float, seed: int = 0) -> tuple[Transcript, Transcript]:
    """(visemes+words+sentences+emotions, phonemes+words+emotions) transcripts, 1 ms grid."""
    rng = random.Random(seed)
    visemes, phones, words = [], [], []
    t = 0
    word_start, in_word = 0, 0
    names = sorted(sets.CANONICAL)
    while t < seconds * 1000:
        length = rng.randint(30, 150)
        visemes.append(Viseme(t / 1000, (t + length) / 1000, rng.choice(names)))
        phones.append(Phoneme(t / 1000, (t + length) / 1000, rng.choice(ARPABET), "arpabet"))
        in_word += 1
        if in_word == 4:
            words.append(Word(word_start / 1000, (t + length) / 1000, "word"))
            word_start, in_word = t + length, 0
        t += length
    emotions = [Emotion(i * 10.0, "joy", 0.5) for i in range(int(seconds // 10))]
    text, words = words_text(words)
    sentences = [
        Sentence(words[i].start, words[min(i + 9, len(words) - 1)].end) for i in range(0, len(words), 10)
    ]
    return (
        Transcript(events=tuple(visemes + words + sentences + emotions), duration=t / 1000, text=text),
        Transcript(events=tuple(phones + words + emotions), duration=t / 1000, alphabet="arpabet", text=text),
    )


def median_seconds(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--minutes", type=float, default=60.0)
    args = parser.parse_args()
    seconds = args.minutes * 60
    visemes, phones = speech(seconds)
    formats = builtin_formats()
    cases = [
        ("rhubarb-json", ".json", visemes),
        ("rhubarb-tsv", ".tsv", visemes),
        ("rhubarb-xml", ".xml", visemes),
        ("azure-visemes", ".azure.json", visemes),
        ("polly", ".marks", visemes),
        ("textgrid", ".TextGrid", phones),
        ("mbrola", ".pho", phones),
    ]
    count = sum(isinstance(e, Viseme) for e in visemes.events)
    print(f"{args.minutes:g} min of speech, {count} visemes or phonemes; median of {args.runs} runs")
    print(f"{'format':<15} {'MB':>6} {'read s':>8} {'events/s':>10} {'write s':>8}")
    with tempfile.TemporaryDirectory() as folder:
        for name, suffix, transcript in cases:
            path = Path(folder) / f"speech{suffix}"
            fmt = formats[name]
            write = median_seconds(lambda fmt=fmt, t=transcript, p=path: fmt.write(t, p), args.runs)
            count = len(fmt.read(path).events)
            read = median_seconds(lambda fmt=fmt, p=path: fmt.read(p), args.runs)
            size = path.stat().st_size / 1e6
            print(f"{name:<15} {size:>6.1f} {read:>8.3f} {count / read:>10.0f} {write:>8.3f}")
        track = FaceTrack(ALL_CHANNELS)
        rng = random.Random(1)
        for channel in ALL_CHANNELS:
            times = [i * 0.08 for i in range(int(seconds / 0.08))]
            track.add_keys(channel, times, [rng.random() for _ in times])
        path = Path(folder) / "weights.csv"
        fps = 30.0
        csv_s = median_seconds(lambda: write_channel_csv(track, path, fps, seconds), max(1, args.runs // 2))
        frames = int(seconds * fps) + 1
        print(f"channel CSV: {frames} frames x {len(ALL_CHANNELS)} channels in {csv_s:.2f} s "
              f"({frames / csv_s:.0f} frames/s, {path.stat().st_size / 1e6:.1f} MB)")  # fmt: skip


if __name__ == "__main__":
    main()
