"""Lip-sync offset and drift from a live session's logs (JSON lines).

    python tools/sync_report.py --frames frames.jsonl [--blocks blocks.jsonl] [--json]

frames.jsonl (LiveConfig.frame_log): one line per frame, `media` (the time the drawn
pose was sampled at), `swap` (monotonic time of the buffer swap) and `heard` (the
sink clock at the swap). blocks.jsonl (the sink's `log`): one line per audio block,
`sample` (its first sample on the session timeline), `frames`, `dac` (monotonic
time that sample reached the speaker). With blocks, "heard at the swap" is
interpolated between the two blocks around each swap, independently of the clock
the driver read; without, the logged `heard` is used.

Offset = media drawn - media heard at the swap, in ms: positive means the face is
ahead of the sound. Drift is the slope of the offset over the session (ms per
minute); rate is how far the audio clock runs from the monotonic clock (ppm).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np


def read_jsonl(path: Path) -> tuple[dict, list[dict]]:
    lines = [json.loads(line) for line in Path(path).read_text(encoding="utf-8").splitlines() if line.strip()]
    if not lines:
        raise SystemExit(f"{path}: empty log")
    header = lines[0] if "kind" in lines[0] else {}
    return header, lines[1:] if header else lines


def heard_from_blocks(swaps: np.ndarray, blocks: list[dict], sample_rate: int) -> np.ndarray:
    """Media time heard at each swap, interpolated on the blocks' (DAC time, sample) pairs."""
    dac = np.array([b["dac"] for b in blocks], dtype=np.float64)
    sample = np.array([b["sample"] for b in blocks], dtype=np.float64)
    order = np.argsort(dac, kind="stable")
    dac, sample = dac[order], sample[order]
    index = np.clip(np.searchsorted(dac, swaps, side="right") - 1, 0, len(dac) - 1)
    return (sample[index] + (swaps - dac[index]) * sample_rate) / sample_rate


def report(frames: list[dict], blocks: list[dict] | None = None, sample_rate: int | None = None) -> dict:
    """The offset distribution (ms), drift (ms/min) and audio clock rate (ppm)."""
    media = np.array([f["media"] for f in frames], dtype=np.float64)
    swap = np.array([f["swap"] for f in frames], dtype=np.float64)
    if blocks:
        if not sample_rate:
            raise ValueError("a block log needs its sample rate")
        inside = (swap >= blocks[0]["dac"]) & (swap <= blocks[-1]["dac"])
        media, swap = media[inside], swap[inside]
        heard = heard_from_blocks(swap, blocks, sample_rate)
    else:
        heard = np.array([f["heard"] for f in frames], dtype=np.float64)
    if len(media) < 2:
        raise ValueError("fewer than two frames to compare")
    offset = (media - heard) * 1e3
    minutes = (swap - swap[0]) / 60.0
    slope = float(np.polyfit(minutes, offset, 1)[0]) if minutes[-1] > 0 else 0.0
    tenth = max(1, len(offset) // 10)
    result = {
        "frames": len(offset),
        "seconds": float(swap[-1] - swap[0]),
        "median_ms": float(np.median(offset)),
        "p5_ms": float(np.percentile(offset, 5)),
        "p95_ms": float(np.percentile(offset, 95)),
        "p95_abs_ms": float(np.percentile(np.abs(offset), 95)),
        "max_abs_ms": float(np.max(np.abs(offset))),
        "drift_ms_per_min": slope,
        "first_tenth_median_ms": float(np.median(offset[:tenth])),
        "last_tenth_median_ms": float(np.median(offset[-tenth:])),
    }
    if blocks and len(blocks) > 2:
        dac = np.array([b["dac"] for b in blocks])
        media_blocks = np.array([b["sample"] for b in blocks]) / sample_rate
        rate = np.polyfit(dac - dac[0], media_blocks - media_blocks[0], 1)[0]
        result["audio_rate_ppm"] = float((rate - 1.0) * 1e6)
        result["blocks"] = len(blocks)
        result["dropped_blocks"] = int(
            sum(1 for a, b in itertools.pairwise(blocks) if a["sample"] + a["frames"] != b["sample"])
        )
    return result


def format_report(result: dict) -> str:
    lines = [
        f"frames {result['frames']} over {result['seconds']:.1f} s",
        f"offset (drawn - heard): median {result['median_ms']:+.2f} ms, 5..95% "
        f"{result['p5_ms']:+.2f} .. {result['p95_ms']:+.2f} ms, 95% |offset| {result['p95_abs_ms']:.2f} ms, "
        f"max |offset| {result['max_abs_ms']:.2f} ms",
        f"drift {result['drift_ms_per_min']:+.3f} ms/min"
        f" (first tenth {result['first_tenth_median_ms']:+.2f} ms,"
        f" last tenth {result['last_tenth_median_ms']:+.2f} ms)",
    ]
    if "audio_rate_ppm" in result:
        lines.append(
            f"audio clock {result['audio_rate_ppm']:+.1f} ppm against the monotonic clock; "
            f"{result['blocks']} blocks, {result['dropped_blocks']} dropped"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=Path, required=True, help="The driver's frame log.")
    parser.add_argument("--blocks", type=Path, help="The sink's block log.")
    parser.add_argument("--json", action="store_true", help="Print the figures as one JSON object.")
    args = parser.parse_args(argv)
    _, frames = read_jsonl(args.frames)
    blocks, rate = None, None
    if args.blocks is not None:
        header, blocks = read_jsonl(args.blocks)
        rate = header.get("sample_rate")
    result = report(frames, blocks, rate)
    print(json.dumps(result) if args.json else format_report(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
