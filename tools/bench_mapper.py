"""Benchmark the visemes mapper: how much faster than real time it maps, and what it yields.

    .venv/bin/python tools/bench_mapper.py [--runs 5]

Prints, per coarticulation model, the median over runs of: map() time per second of
audio and the ratio to real time, the cost of one live feed(), one track sample
(a frame), viseme changes per second (argmax at 100 Hz) and track keys per second.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from mimika.pipeline import visemes as sets
from mimika.pipeline.channels import VISEMES
from mimika.pipeline.events import AudioChunk, Phoneme
from mimika.pipeline.plugins import load_registry

TEXT = (
    "Good morning everybody. Before we begin, I would like to thank all of you for coming here today; "
    "it is wonderful to see so many familiar faces. My brother Bob moved five big boxes of vivid paintings "
    "from the basement, and nobody believed him when he said that it only took him a few minutes."
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    registry = load_registry()
    synth_cls = registry.get("synthesizer", "espeak").factory
    mapper_cls = registry.get("mapper", "visemes").factory
    synth = synth_cls(synth_cls.Config(voice="en-us"))
    items = list(synth.synthesize(TEXT))
    synth.close()
    events = [i for i in items if not isinstance(i, AudioChunk)]
    end = max(i.end for i in items if isinstance(i, AudioChunk))
    phonemes = [e for e in events if isinstance(e, Phoneme)]
    sounding = [p for p in phonemes if sets.phoneme_to_viseme(p.symbol) != "sil"]
    print(f"text: {end:.2f} s of en-us speech, {len(phonemes)} phonemes; median of {args.runs} runs")
    for mode in ("dominance", "linear"):
        map_s, feed_us, sample_us = [], [], []
        for _ in range(args.runs):
            mapper = mapper_cls(mapper_cls.Config(coarticulation=mode))
            t0 = time.perf_counter()
            track = mapper.map(events, end)
            map_s.append(time.perf_counter() - t0)
            live = mapper_cls(mapper_cls.Config(coarticulation=mode))
            t0 = time.perf_counter()
            for e in events:
                live.feed(e)
            feed_us.append((time.perf_counter() - t0) / len(events) * 1e6)
            frames = np.arange(0.0, end, 1 / 60)
            out = np.empty(len(track.channels))
            t0 = time.perf_counter()
            for t in frames:
                track.sample(t, out)
            sample_us.append((time.perf_counter() - t0) / len(frames) * 1e6)
        idx = [track.index[v] for v in VISEMES]
        span = np.arange(sounding[0].start, sounding[-1].end, 0.01)
        winners = np.array([track.sample(t)[idx] for t in span]).argmax(axis=1)
        changes = np.count_nonzero(np.diff(winners)) / (span[-1] - span[0])
        m, feed, sample = statistics.median(map_s), statistics.median(feed_us), statistics.median(sample_us)
        print(
            f"{mode:9s}  map {m / end * 1000:6.2f} ms per audio second ({end / m:6.0f}x real time)  "
            f"feed {feed:6.0f} us/event  sample {sample:5.1f} us/frame  "
            f"{changes:4.2f} viseme changes/s  {track.key_count() / end:5.0f} keys/s"
        )


if __name__ == "__main__":
    main()
