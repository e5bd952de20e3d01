"""Plot a FaceTrack: the audio waveform with phoneme labels, viseme weights, emotions, idle.

    .venv/bin/python tools/plot_track.py "Hello [joy] world, nice to see you" -o docs/track.png

Synthesizes the text with the espeak plugin, maps it with the visemes mapper (both
from the plugin registry, as a profile would) and draws one PNG, so a change in
coarticulation or emotion ramps can be seen, not only measured.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mimika.pipeline.channels import EXPRESSIONS, VISEMES
from mimika.pipeline.events import AudioChunk, Emotion, Phoneme
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.track import FaceTrack


def synthesize(text: str, voice: str) -> tuple[np.ndarray, int, list]:
    registry = load_registry()
    synth_cls = registry.get("synthesizer", "espeak").factory
    synth = synth_cls(synth_cls.Config(voice=voice))
    chunks, events = [], []
    for item in synth.synthesize(text):
        (chunks if isinstance(item, AudioChunk) else events).append(item)
    synth.close()
    rate = chunks[0].sample_rate if chunks else synth.sample_rate
    total = max((c.end_sample for c in chunks), default=0)
    audio = np.zeros(total, dtype=np.float32)
    for c in chunks:
        audio[c.start_sample : c.end_sample] = c.samples
    return audio, rate, events


def map_events(events: list, end_time: float, tail: float, **config) -> FaceTrack:
    registry = load_registry()
    mapper_cls = registry.get("mapper", "visemes").factory
    mapper = mapper_cls(mapper_cls.Config(**config))
    mapper.map(events, end_time)
    mapper.advance(end_time + tail)
    return mapper.track


def plot(
    audio: np.ndarray, rate: int, events: list, track: FaceTrack, duration: float, path: Path, title: str
) -> None:
    times = np.arange(0.0, duration, 0.005)
    values = np.array([track.sample(t) for t in times])
    col = track.index
    fig, axes = plt.subplots(
        4, 1, figsize=(13, 9.5), sharex=True, gridspec_kw={"height_ratios": [1.2, 2.2, 1, 1.2]}
    )
    ax = axes[0]
    t_audio = np.arange(len(audio)) / rate
    ax.plot(t_audio, audio, lw=0.4, color="0.4")
    ax.set_ylabel("audio")
    ax.set_ylim(-1, 1)
    for i, e in enumerate(ev for ev in events if isinstance(ev, Phoneme)):
        ax.axvline(e.start, color="0.85", lw=0.5)
        ax.text(
            0.5 * (e.start + e.end),
            0.75 - 0.3 * (i % 2),
            e.symbol,
            ha="center",
            fontsize=7,
            family="monospace",
        )
    ax.set_title(title)

    ax = axes[1]
    cmap = plt.get_cmap("tab20")
    for k, name in enumerate(VISEMES):
        y = values[:, col[name]]
        if y.max() < 0.05:
            continue
        ax.plot(times, y, lw=1.2, color=cmap(k % 20), label=name)
        peak = int(np.argmax(y))
        ax.text(times[peak], y[peak] + 0.02, name, fontsize=7, color=cmap(k % 20), ha="center")
    ax.set_ylabel("viseme weight")
    ax.set_ylim(0, 1.1)
    ax.legend(ncol=8, fontsize=7, loc="upper right")

    ax = axes[2]
    for name in EXPRESSIONS:
        y = values[:, col[name]]
        if y.max() > 0.01:
            ax.plot(times, y, lw=1.5, label=name)
    for e in events:
        if isinstance(e, Emotion):
            ax.axvline(e.start, color="0.6", ls="--", lw=0.8)
            ax.text(e.start, 1.02, f"[{e.name} {e.intensity:.0%}]", fontsize=8)
    ax.set_ylabel("emotion")
    ax.set_ylim(0, 1.15)
    ax.legend(fontsize=7, loc="lower right")

    ax = axes[3]
    ax.plot(times, values[:, col["blink"]], lw=1.2, label="blink")
    ax.plot(times, values[:, col["breath"]], lw=1.0, label="breath")
    for name in ("gaze_x", "gaze_y", "head_yaw", "head_pitch", "head_roll"):
        ax.plot(times, values[:, col[name]] * 5, lw=0.9, label=f"{name} x5 (rad)")
    ax.set_ylabel("idle")
    ax.set_xlabel("audio time (s)")
    ax.legend(ncol=4, fontsize=7, loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("text", nargs="?", default="Hello [joy] world, nice to see you")
    parser.add_argument("-o", "--output", type=Path, default=Path("docs/track.png"))
    parser.add_argument("--voice", default="en-us")
    parser.add_argument("--coarticulation", choices=("dominance", "linear"), default="dominance")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tail", type=float, default=1.5, help="seconds of idle life after the speech")
    args = parser.parse_args()
    audio, rate, events = synthesize(args.text, args.voice)
    end = len(audio) / rate
    track = map_events(events, end, args.tail, coarticulation=args.coarticulation, seed=args.seed)
    title = f'"{args.text}"  ({args.voice}, {args.coarticulation}, seed {args.seed})'
    plot(audio, rate, events, track, end + args.tail, args.output, title)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
