"""Lip-sync benchmark: does every speech shape show, every closure close, the mouth lead?

    .venv/bin/python tools/bench_lipsync.py            # tools/lipsync_corpus.yaml, all 53
    .venv/bin/python tools/bench_lipsync.py --quick    # the entries marked quick
    .venv/bin/python tools/bench_lipsync.py --set lead=0.04 --per-clip
    .venv/bin/python tools/bench_lipsync.py --synthesizer piper   # the English entries in Piper's voice

Each sentence is spoken by espeak-ng (or, with --synthesizer piper, by Piper's voice: the
English entries, rate 170 wpm read as Piper's natural speed), mapped by the `visemes` mapper (idle life off: no
blinks, gaze or head sway in the pixels) and rendered to a 160x160, 30 fps MP4 with the
camera on the mouth (renders are cached by content in --cache and reused). Measured:
- edit: normalized edit distance from the reference (espeak's phonemes mapped with
  Mimika's own table, the documented exceptions /h/ and schwa between consonants left
  out; runs and silence collapsed) to the argmax viseme sequence of the track at 100 Hz;
  `edit+exc` keeps the exceptions in the reference;
- visible: share of phonemes (exceptions left out) whose viseme reaches >= 0.5 in
  their span (shifted by the mapper's lead);
- closures: p/b/m with a frame of PP >= 0.95 at 30 fps, judged in pixels: a frame is
  closed when its mouth is as near the rendered pure PP pose as a rendered
  0.95 PP + 0.05 X is, for the farthest X; at 60 fps from the track at the frame times;
  and the media time PP >= 0.95 lasts (goal >= 40 ms). f/v likewise with FF >= 0.9;
- round: rounded vowels and glides (the ou/oh parts of aU, oU, w, u:, OI, ...) reaching
  ou + oh >= 0.6;
- lead: how far the mouth moves before the sound (ms, tools/av_sync.py on the MP4),
  and whether av_sync recovers the audio shifted by +-40 and +-100 ms within 5 ms (the
  decoded audio is shifted in memory, the picture kept).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pydantic
import yaml
from sequences import collapse, edit_distance  # tools/ is this script's folder

from mimika.pipeline.audio import concat_chunks
from mimika.pipeline.channels import ALL_CHANNELS, VISEMES
from mimika.pipeline.events import AudioChunk, Phoneme
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import AudioTrack, Scene
from mimika.pipeline.track import FaceTrack
from mimika.pipeline.visemes import phoneme_to_visemes
from mimika.plugins.visemes.coarticulation import is_consonant
from mimika.plugins.visemes.mapper import VisemeMapper, transparent_kind
from mimika.plugins.visemes.stream import split_glide

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "tools" / "lipsync_corpus.yaml"
QUIET = {"blink": False, "gaze": False, "head_motion": False, "breathing": False}
SIZE = 160
FPS = 30.0
TESSELLATION = 64
CRF = 8
CAMERA = {"distance": 0.2, "target": (0.0, -0.072, 0.05)}
VISIBLE, PP_CLOSED, FF_CLOSED, ROUNDED = 0.5, 0.95, 0.9, 0.6
MIN_CLOSED_S = 0.04
SHIFTS_MS = (-100.0, -40.0, 40.0, 100.0)
SHIFT_TOLERANCE_MS = 5.0
IDX = {v: i for i, v in enumerate(VISEMES)}


def load_av_sync():
    spec = importlib.util.spec_from_file_location("av_sync", ROOT / "tools" / "av_sync.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["av_sync"] = module
    spec.loader.exec_module(module)
    return module


av_sync = load_av_sync()


# ---------------------------------------------------------------- corpus


@dataclass(frozen=True)
class Entry:
    text: str
    voice: str = "en-us"
    rate: int = 170
    quick: bool = False


def load_corpus(path: Path) -> list[Entry]:
    """The sentences; a bad entry is one line naming the file, the entry and the key."""
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise SystemExit(f"bench_lipsync: {path}: {exc}".splitlines()[0]) from None
    if not isinstance(raw, dict) or not isinstance(raw.get("sentences"), list):
        raise SystemExit(f"bench_lipsync: {path}: needs a list under 'sentences'")
    out = []
    for i, item in enumerate(raw["sentences"]):
        if not isinstance(item, dict) or not isinstance(item.get("text"), str):
            raise SystemExit(f"bench_lipsync: {path}: sentences[{i}]: needs a 'text' string")
        unknown = set(item) - {"text", "voice", "rate", "quick"}
        if unknown:
            raise SystemExit(f"bench_lipsync: {path}: sentences[{i}]: unknown key {sorted(unknown)[0]!r}")
        for key, kind in (("voice", str), ("rate", int), ("quick", bool)):
            if key in item and not isinstance(item[key], kind):
                raise SystemExit(f"bench_lipsync: {path}: sentences[{i}].{key}: expected {kind.__name__}")
        out.append(Entry(**item))
    return out


# ---------------------------------------------------------------- speech and track


@dataclass
class Clip:
    entry: Entry
    phonemes: list[Phoneme]
    audio: np.ndarray
    rate: int
    duration: float
    track: FaceTrack
    lead: float
    grid: np.ndarray = field(default_factory=lambda: np.zeros(0))
    weights: np.ndarray = field(default_factory=lambda: np.zeros((0, 15)))
    """Viseme weights sampled every millisecond on `grid`."""


def speak(entry: Entry, mapper_config: dict, synthesizer: str = "espeak") -> Clip:
    registry = load_registry()
    synth_cls = registry.get("synthesizer", synthesizer).factory
    if synthesizer == "piper":
        synth = synth_cls(synth_cls.Config(rate=entry.rate / 170))
    else:
        synth = synth_cls(synth_cls.Config(voice=entry.voice, rate=entry.rate))
    items = list(synth.synthesize(entry.text))
    synth.close()
    chunks = [i for i in items if isinstance(i, AudioChunk)]
    events = sorted((i for i in items if not isinstance(i, AudioChunk)), key=lambda e: e.start)
    rate = chunks[0].sample_rate
    audio = concat_chunks(chunks)
    duration = len(audio) / rate
    mapper = VisemeMapper(VisemeMapper.Config(**{**QUIET, **mapper_config}))
    track = mapper.map(events, duration)
    clip = Clip(
        entry, [e for e in events if isinstance(e, Phoneme)], audio, rate, duration, track, mapper.config.lead
    )
    clip.grid = np.arange(0.0, duration, 0.001)
    idx = [track.index[v] for v in VISEMES]
    clip.weights = np.array([track.sample(t)[idx] for t in clip.grid])
    return clip


@dataclass(frozen=True)
class Ref:
    viseme: str
    start: float
    end: float
    symbol: str
    weak: bool
    """A documented exception: /h/, or a schwa between consonants."""


def reference(phonemes: list[Phoneme]) -> list[Ref]:
    """The phonemes as the table maps them (glides split as the mapper splits them), silence left out."""
    parts: list[tuple[Phoneme, str, float, float, str]] = []
    for p in phonemes:
        for viseme, a, b in split_glide(phoneme_to_visemes(p.symbol, p.alphabet), p.start, p.end) or []:
            parts.append((p, viseme, a, b, transparent_kind(p.symbol, p.alphabet)))
    out = []
    for i, (p, viseme, a, b, kind) in enumerate(parts):
        weak = kind == "h"
        if kind == "schwa" and 0 < i < len(parts) - 1:
            prev, nxt = parts[i - 1], parts[i + 1]
            weak = (
                prev[3] == a
                and nxt[2] == b
                and is_consonant(prev[1])
                and is_consonant(nxt[1])
                and prev[0] is not p
            )
        if viseme != "sil" and b > a:
            out.append(Ref(viseme, a, b, p.symbol, weak))
    return out


def closures(refs: list[Ref]) -> list[Ref]:
    """The PP and FF references, back-to-back ones of one viseme joined ("Bob bought": one closure)."""
    out: list[Ref] = []
    for r in refs:
        if r.viseme not in ("PP", "FF"):
            continue
        if out and out[-1].viseme == r.viseme and abs(out[-1].end - r.start) < 1e-9:
            out[-1] = Ref(r.viseme, out[-1].start, r.end, out[-1].symbol + r.symbol, False)
        else:
            out.append(r)
    return out


def argmax_sequence(clip: Clip) -> list[str]:
    every_10ms = clip.weights[::10]
    return collapse([VISEMES[i] for i in every_10ms.argmax(axis=1)])


def span(clip: Clip, ref: Ref, widen: float = 0.0) -> slice:
    lo = np.searchsorted(clip.grid, ref.start - clip.lead - widen)
    hi = np.searchsorted(clip.grid, ref.end - clip.lead + widen, side="right")
    return slice(int(lo), int(max(hi, lo + 1)))


def closed_run(clip: Clip, ref: Ref, level: float) -> tuple[float, float]:
    """(seconds, off-centre seconds) of the run of `level` or more nearest the phoneme's centre."""
    closed = clip.weights[:, IDX[ref.viseme]] >= level
    centre = 0.5 * (ref.start + ref.end) - clip.lead
    s = span(clip, ref, 0.03)
    hits = np.nonzero(closed[s])[0] + s.start
    if len(hits) == 0:
        return 0.0, float("nan")
    k = hits[np.argmin(np.abs(clip.grid[hits] - centre))]
    lo, hi = k, k
    while lo > 0 and closed[lo - 1]:
        lo -= 1
    while hi + 1 < len(closed) and closed[hi + 1]:
        hi += 1
    return (hi - lo + 1) * 0.001, 0.5 * (clip.grid[lo] + clip.grid[hi]) - centre


def frames_in(ref: Ref, lead: float, fps: float) -> np.ndarray:
    """Frame indices whose time lies in the phoneme's span (shifted by the lead), or within
    half the minimum closure of its centre."""
    centre = 0.5 * (ref.start + ref.end) - lead
    lo = min(ref.start - lead, centre - 0.5 * MIN_CLOSED_S)
    hi = max(ref.end - lead, centre + 0.5 * MIN_CLOSED_S)
    return np.arange(np.ceil(lo * fps - 1e-9), np.floor(hi * fps + 1e-9) + 1).astype(int)


# ---------------------------------------------------------------- pixels


def _stage(kind: str, name: str, **config):
    cls = load_registry().get(kind, name).factory
    return cls(cls.Config(**config))


def render(track: FaceTrack, duration: float, audio: AudioTrack | None, path: Path) -> None:
    animator = _stage("animator", "nurbs", model="head", tessellation=TESSELLATION)
    renderer = _stage("renderer", "video", path=path, size=(SIZE, SIZE), fps=FPS, crf=CRF, camera=CAMERA)
    animator.bind(track)
    frames = max(1, int(np.ceil(duration * FPS - 1e-9)))
    renderer.open(Scene(parts=animator.topology(), duration=frames / FPS, audio=audio))
    for i in range(frames):
        renderer.draw(animator.mesh_at(i / FPS), i / FPS)
    renderer.close()
    animator.close()


def cached_render(
    clip_track: FaceTrack, duration: float, audio: AudioTrack | None, cache: Path, tag: str
) -> Path:
    """The MP4 of a track, reused when the same frames and audio were rendered before."""
    digest = hashlib.sha1(f"{tag} {SIZE} {FPS} {CAMERA} {TESSELLATION} {CRF}".encode())
    for model in sorted((ROOT / "plugins" / "nurbs" / "models").glob("*")):  # a rebuilt head renders anew
        digest.update(f"{model.name} {model.stat().st_size} {model.stat().st_mtime_ns}".encode())
    frames = np.arange(max(1, int(np.ceil(duration * FPS - 1e-9)))) / FPS
    digest.update(np.round(np.array([clip_track.sample(t) for t in frames]), 6).tobytes())
    if audio is not None:
        digest.update(np.asarray(audio.samples).tobytes())
    path = cache / f"{digest.hexdigest()[:16]}.mp4"
    if not path.exists():
        partial = path.with_suffix(".part.mp4")
        render(clip_track, duration, audio, partial)
        partial.rename(path)
    return path


CALIBRATION = [("PP", 1.0, None)] + [("PP", PP_CLOSED, v) for v in VISEMES if v != "PP"]
CALIBRATION += [("FF", 1.0, None)] + [("FF", FF_CLOSED, v) for v in VISEMES if v != "FF"]


@dataclass
class Calibration:
    box: tuple[int, int, int, int]
    pure: dict[str, np.ndarray]
    threshold: dict[str, float]

    def distance(self, luma: np.ndarray, viseme: str) -> float:
        x, y, w, h = self.box
        return float(np.abs(luma[y : y + h, x : x + w] - self.pure[viseme]).mean())


def calibrate(cache: Path) -> Calibration:
    """Renders the pure PP and FF poses and the farthest poses that still count as closed."""
    track = FaceTrack(ALL_CHANNELS, defaults={"sil": 0.0})
    poses = CALIBRATION * 2  # the second pass is measured: the encoder has settled
    for i, (viseme, weight, other) in enumerate(poses):
        for name in VISEMES:
            value = weight if name == viseme else (1.0 - weight if name == other else 0.0)
            track.add_keys(name, [i / FPS, (i + 0.999) / FPS], [value, value])
    path = cached_render(track, len(poses) / FPS, None, cache, "calibration")
    lumas = decode_lumas(path)[len(CALIBRATION) :]
    spread = lumas.std(axis=0)
    changing = spread > 0.25 * spread.max()
    ys, xs = np.nonzero(changing)
    box = (int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1))
    x, y, w, h = box
    pure = {v: lumas[CALIBRATION.index((v, 1.0, None))][y : y + h, x : x + w] for v in ("PP", "FF")}
    cal = Calibration(box, pure, {})
    for v in ("PP", "FF"):
        cal.threshold[v] = max(
            cal.distance(lumas[i], v) for i, c in enumerate(CALIBRATION) if c[0] == v and c[2]
        )
    return cal


def decode_lumas(path: Path) -> np.ndarray:
    import av

    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="gray").astype(np.float32) for f in container.decode(video=0)])


# ---------------------------------------------------------------- one clip


@dataclass
class Result:
    entry: Entry
    ref_len: int = 0
    edit: int = 0
    ref_len_all: int = 0
    edit_all: int = 0
    shown: int = 0
    counted: int = 0
    pp: list[tuple[bool, bool, float, float, str]] = field(default_factory=list)
    """Per p/b/m: closed frame at 30 fps (pixels), at 60 fps (track), closed s, off-centre s, symbol."""
    ff: list[tuple[bool, bool, float, float, str]] = field(default_factory=list)
    rounded: list[bool] = field(default_factory=list)
    lead_ms: float = float("nan")
    confidence: float = 0.0
    sync_error: str = ""
    shift_errors_ms: list[float] = field(default_factory=list)
    missed: list[str] = field(default_factory=list)


def measure(clip: Clip, cal: Calibration, cache: Path) -> Result:
    res = Result(clip.entry)
    refs = reference(clip.phonemes)
    hyp = argmax_sequence(clip)
    strict = collapse([r.viseme for r in refs if not r.weak])
    full = collapse([r.viseme for r in refs])
    res.ref_len, res.edit = len(strict), edit_distance(strict, hyp)
    res.ref_len_all, res.edit_all = len(full), edit_distance(full, hyp)
    path = cached_render(clip.track, clip.duration, AudioTrack(clip.audio, clip.rate), cache, "clip")
    lumas = decode_lumas(path)
    for r in refs:
        if not r.weak:
            peak = float(clip.weights[span(clip, r), IDX[r.viseme]].max())
            res.counted += 1
            res.shown += peak >= VISIBLE
            if peak < VISIBLE:
                res.missed.append(f"{r.symbol}:{r.viseme}={peak:.2f}")
        if r.viseme in ("ou", "oh"):
            s = span(clip, r)
            res.rounded.append(
                float((clip.weights[s, IDX["ou"]] + clip.weights[s, IDX["oh"]]).max()) >= ROUNDED
            )
    for r in closures(refs):
        level = PP_CLOSED if r.viseme == "PP" else FF_CLOSED
        frames30 = [i for i in frames_in(r, clip.lead, FPS) if 0 <= i < len(lumas)]
        pixel = any(cal.distance(lumas[i], r.viseme) <= cal.threshold[r.viseme] for i in frames30)
        t60 = frames_in(r, clip.lead, 60.0) / 60.0
        track60 = any(clip.track.value(r.viseme, t) >= level for t in t60)
        seconds, off = closed_run(clip, r, level)
        (res.pp if r.viseme == "PP" else res.ff).append((pixel, track60, seconds, off, r.symbol))
    sync(res, path)
    return res


def sync(res: Result, path: Path) -> None:
    lumas, fps, audio, rate = av_sync.load(path)
    box = av_sync.find_mouth(lumas)
    mouth, motion = av_sync.mouth_signal(lumas, box), av_sync.motion_signal(lumas, box)
    try:
        offset, _, res.confidence, _ = av_sync.measure_signals(mouth, audio, rate, fps, motion=motion)
    except av_sync.SyncError as exc:
        res.sync_error = str(exc)
        return
    res.lead_ms = -offset
    for shift_ms in SHIFTS_MS:  # the sound later by shift_ms: the mouth leads by that much more
        n = round(abs(shift_ms) * rate / 1000)
        moved = np.concatenate([np.zeros(n, audio.dtype), audio])[: len(audio)] if shift_ms > 0 else audio[n:]
        try:
            got, _, _, _ = av_sync.measure_signals(mouth, moved, rate, fps, motion=motion)
        except av_sync.SyncError:
            res.shift_errors_ms.append(float("inf"))
            continue
        res.shift_errors_ms.append(abs(-got - res.lead_ms - shift_ms))


# ---------------------------------------------------------------- report


def pct(hits: int, total: int) -> str:
    return f"{100.0 * hits / total:5.1f}% ({hits}/{total})" if total else "  -"


def table(results: list[Result], seconds: float) -> str:
    pp = [c for r in results for c in r.pp]
    ff = [c for r in results for c in r.ff]
    rounded = [h for r in results for h in r.rounded]
    leads = [r.lead_ms for r in results if not r.sync_error]
    shifts = [e for r in results for e in r.shift_errors_ms]
    edit = sum(r.edit for r in results) / max(1, sum(r.ref_len for r in results))
    edit_all = sum(r.edit_all for r in results) / max(1, sum(r.ref_len_all for r in results))
    in_range = sum(0.0 <= x <= 60.0 for x in leads)
    refused = sum(bool(r.sync_error) for r in results)
    rows = [
        (
            "edit distance to the phoneme reference",
            f"{edit:.3f} ({edit_all:.3f} with /h/ and schwa)",
            "<= 0.10",
        ),
        (
            "phonemes visible (>= 0.5)",
            pct(sum(r.shown for r in results), sum(r.counted for r in results)),
            ">= 95%",
        ),
        ("p/b/m closed frame, 30 fps (pixels)", pct(sum(c[0] for c in pp), len(pp)), "100%"),
        ("p/b/m closed frame, 60 fps (track)", pct(sum(c[1] for c in pp), len(pp)), "100%"),
        ("p/b/m closed >= 40 ms (track)", pct(sum(c[2] >= MIN_CLOSED_S - 5e-4 for c in pp), len(pp)), "100%"),
        ("f/v FF frame, 30 fps (pixels)", pct(sum(c[0] for c in ff), len(ff)), "100%"),
        ("f/v FF >= 0.9 frame, 60 fps (track)", pct(sum(c[1] for c in ff), len(ff)), "100%"),
        (
            "f/v FF >= 0.9 for >= 40 ms (track)",
            pct(sum(c[2] >= MIN_CLOSED_S - 5e-4 for c in ff), len(ff)),
            "100%",
        ),
        ("rounding (ou + oh >= 0.6)", pct(sum(rounded), len(rounded)), ">= 90%"),
        (
            "mouth lead, ms (av_sync on the MP4)",
            f"median {statistics.median(leads):+.1f}, {min(leads):+.1f} .. {max(leads):+.1f}"
            if leads
            else "-",
            "[0, +60] every clip",
        ),
        (
            "clips with lead in [0, 60] ms",
            pct(in_range, len(results)) + f"; av_sync refused {refused}",
            "100%",
        ),
        (
            "av_sync recovers +-40/+-100 ms shifts within 5 ms",
            pct(sum(e <= SHIFT_TOLERANCE_MS for e in shifts), len(shifts))
            + f"; {sum(e == float('inf') for e in shifts)} refused, worst answer off by "
            + f"{max([e for e in shifts if e != float('inf')], default=0.0):.1f} ms",
            "100%",
        ),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [
        f"{len(results)} clips, {seconds:.0f} s",
        f"| {'measure':{width}s} | figure | goal |",
        f"|{'-' * (width + 2)}|---|---|",
    ]
    lines += [f"| {a:{width}s} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def per_clip(r: Result) -> str:
    pp = sum(c[0] for c in r.pp)
    sync_text = (
        f"lead {r.lead_ms:+6.1f} ms (conf {r.confidence:.2f})"
        if not r.sync_error
        else f"SYNC: {r.sync_error}"
    )
    label = f"{r.entry.voice}@{r.entry.rate} {r.entry.text[:44]}"
    line = (
        f"{label:58s} edit {r.edit / max(1, r.ref_len):.2f}  visible {r.shown}/{r.counted}  "
        f"PP {pp}/{len(r.pp)}  FF {sum(c[0] for c in r.ff)}/{len(r.ff)}  round {sum(r.rounded)}/{len(r.rounded)}  "
        f"{sync_text}"
    )
    if r.missed:
        line += "  missed " + " ".join(r.missed[:6])
    return line


def parse_set(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"bench_lipsync: --set {item!r}: expected KEY=VALUE (a mapper key)")
        out[key] = yaml.safe_load(value)
    try:
        VisemeMapper.Config(**out)
    except pydantic.ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise SystemExit(f"bench_lipsync: --set {where}: {first['msg']}") from None
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corpus", type=Path, default=CORPUS)
    parser.add_argument("--quick", action="store_true", help="only the entries marked quick")
    parser.add_argument("--set", action="append", default=[], help="a mapper key, e.g. lead=0.04")
    parser.add_argument("--per-clip", action="store_true", help="a line per clip too")
    parser.add_argument("--synthesizer", choices=("espeak", "piper"), default="espeak")
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "mimika-bench-lipsync")
    args = parser.parse_args(argv)
    entries = [e for e in load_corpus(args.corpus) if e.quick or not args.quick]
    if args.synthesizer == "piper":  # the voice here is English
        entries = [e for e in entries if e.voice.startswith("en")]
    config = parse_set(args.set)
    args.cache.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    cal = calibrate(args.cache)
    results = []
    for entry in entries:
        results.append(measure(speak(entry, config, args.synthesizer), cal, args.cache))
        if args.per_clip:
            print(per_clip(results[-1]), flush=True)
    print(table(results, time.perf_counter() - started))
    return 0


if __name__ == "__main__":
    sys.exit(main())
