"""Lip-sync benchmark: does every speech shape show, every closure close, the mouth lead?

    .venv/bin/python tools/bench_lipsync.py            # tools/lipsync_corpus.yaml, all 62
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
  and whether av_sync recovers the audio shifted by +-40, +-100 and +-200 ms within 5 ms (the
  decoded audio is shifted in memory, the picture kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib.util
import itertools
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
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
from mimika.pipeline.runner import with_lead_in
from mimika.pipeline.scene import AudioTrack, Scene
from mimika.pipeline.track import FaceTrack
from mimika.pipeline.visemes import phoneme_to_visemes
from mimika.plugins.visemes.coarticulation import VOWELS, is_consonant
from mimika.plugins.visemes.mapper import VisemeMapper, segment_kind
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
SHIFTS_MS = (-200.0, -100.0, -40.0, 40.0, 100.0, 200.0)
SHIFT_TOLERANCE_MS = 5.0
WRONG_MS = 20.0
"""An av_sync answer farther than this from the truth, at confidence >= 0.5, is a lie."""
FAST_RATE = 230
MIN_VOWEL_S = 0.03
VOLUMES = (50, 100, 200)
"""espeak's volume (100 is its default) for the jaw-loudness pass: -6, 0, +6 dB."""
ONSET_CLASSES = ("PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR")
CLOSURE_DROP_DB = 12.0
"""A stop's closure: the stretch before its release this far below the sound before it."""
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
    lead_of: Callable[[str], float]
    """How far the mouth leads each viseme's sound (the mapper's VisemeStream.lead_of)."""
    grid: np.ndarray = field(default_factory=lambda: np.zeros(0))
    weights: np.ndarray = field(default_factory=lambda: np.zeros((0, 15)))
    """Viseme weights sampled every millisecond on `grid`."""


def speak(entry: Entry, mapper_config: dict, synthesizer: str = "espeak", volume: int = 100) -> Clip:
    """The entry spoken, mapped as `mimika render` maps it (with its lead-in of silence)."""
    registry = load_registry()
    synth_cls = registry.get("synthesizer", synthesizer).factory
    if synthesizer == "piper":
        synth = synth_cls(synth_cls.Config(rate=entry.rate / 170))
    else:
        synth = synth_cls(synth_cls.Config(voice=entry.voice, rate=entry.rate, volume=volume))
    items = list(synth.synthesize(entry.text))
    synth.close()
    chunks = [i for i in items if isinstance(i, AudioChunk)]
    events = sorted((i for i in items if not isinstance(i, AudioChunk)), key=lambda e: e.start)
    mapper = VisemeMapper(VisemeMapper.Config(**{**QUIET, **mapper_config}))
    chunks, events, _ = with_lead_in(chunks, events, mapper.lead_in, FPS)
    rate = chunks[0].sample_rate
    audio = concat_chunks(chunks)
    duration = len(audio) / rate
    track = mapper.map(events, duration, chunks)
    clip = Clip(
        entry,
        [e for e in events if isinstance(e, Phoneme)],
        audio,
        rate,
        duration,
        track,
        mapper.visemes.lead_of,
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
    part: int = 0
    """Which of its phoneme's shapes (a glide has two)."""
    whole: tuple[float, float] = (0.0, 0.0)
    """Its phoneme's span."""
    stop: bool = False
    """A stop or affricate (the mapper's dominance.yaml `stops`): its event marks the release."""
    after: float = -1.0
    """Where the phoneme before it starts (-1: none); a stop's closure lies in that one's time."""


def reference(phonemes: list[Phoneme]) -> list[Ref]:
    """The phonemes as the table maps them (glides split as the mapper splits them), silence left out."""
    parts: list[tuple[Phoneme, str, float, float, str, int]] = []
    for p in phonemes:
        glide = split_glide(phoneme_to_visemes(p.symbol, p.alphabet), p.start, p.end) or []
        for k, (viseme, a, b) in enumerate(glide):
            parts.append((p, viseme, a, b, segment_kind(p.symbol, p.alphabet), k))
    before = {id(b): a.start for a, b in itertools.pairwise(phonemes) if abs(a.end - b.start) < 1e-9}
    out = []
    for i, (p, viseme, a, b, kind, k) in enumerate(parts):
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
            after = before.get(id(p), -1.0)
            out.append(Ref(viseme, a, b, p.symbol, weak, k, (p.start, p.end), kind == "stop", after))
    return out


def closures(refs: list[Ref]) -> list[Ref]:
    """The PP and FF references, back-to-back ones of one viseme joined ("Bob bought": one closure)."""
    out: list[Ref] = []
    for r in refs:
        if r.viseme not in ("PP", "FF"):
            continue
        if out and out[-1].viseme == r.viseme and abs(out[-1].end - r.start) < 1e-9:
            out[-1] = dataclasses.replace(out[-1], end=r.end, symbol=out[-1].symbol + r.symbol)
        else:
            out.append(r)
    return out


def argmax_sequence(clip: Clip) -> list[str]:
    every_10ms = clip.weights[::10]
    return collapse([VISEMES[i] for i in every_10ms.argmax(axis=1)])


def span(clip: Clip, ref: Ref, widen: float = 0.0) -> slice:
    lead = clip.lead_of(ref.viseme)
    lo = np.searchsorted(clip.grid, ref.start - lead - widen)
    hi = np.searchsorted(clip.grid, ref.end - lead + widen, side="right")
    return slice(int(lo), int(max(hi, lo + 1)))


def closed_run(clip: Clip, ref: Ref, level: float) -> tuple[float, float]:
    """(seconds, off-centre seconds) of the run of `level` or more nearest the phoneme's centre."""
    closed = clip.weights[:, IDX[ref.viseme]] >= level
    centre = 0.5 * (ref.start + ref.end) - clip.lead_of(ref.viseme)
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
    shift_confidences: list[float] = field(default_factory=list)
    missed: list[str] = field(default_factory=list)
    vowels_fast: list[bool] = field(default_factory=list)
    """Fast speech: each vowel of MIN_VOWEL_S or more reaching 0.5 on a 30 fps frame."""
    first: tuple[str, float] | None = None
    """The utterance's first sound, when a consonant: (viseme, its best weight on a frame)."""
    onsets: list[tuple[str, float]] = field(default_factory=list)
    """(viseme class, ms its shape reaches half its peak before the acoustic event)."""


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
        r = dataclasses.replace(r, start=acoustic_start(clip, r))  # a stop closes before its release
        level = PP_CLOSED if r.viseme == "PP" else FF_CLOSED
        frames30 = [i for i in frames_in(r, clip.lead_of(r.viseme), FPS) if 0 <= i < len(lumas)]
        pixel = any(cal.distance(lumas[i], r.viseme) <= cal.threshold[r.viseme] for i in frames30)
        t60 = frames_in(r, clip.lead_of(r.viseme), 60.0) / 60.0
        track60 = any(clip.track.value(r.viseme, t) >= level for t in t60)
        seconds, off = closed_run(clip, r, level)
        (res.pp if r.viseme == "PP" else res.ff).append((pixel, track60, seconds, off, r.symbol))
    if clip.entry.rate >= FAST_RATE:
        res.vowels_fast = vowels_shown(clip, refs)
    res.first = first_consonant(clip, refs)
    res.onsets = [(r.viseme, onset_lead_ms(clip, r)) for r in onset_refs(refs)]
    sync(res, path, refs)
    return res


def onset_refs(refs: list[Ref]) -> list[Ref]:
    """The consonants whose onset can be seen: not the second of a run of one shape, weak
    ones between taking that shape ("six slippery", "circumstances": the mouth is already there)."""
    return [
        r
        for i, r in enumerate(refs)
        if r.viseme in ONSET_CLASSES and not r.weak and not _same_before(refs, i)
    ]


def _same_before(refs: list[Ref], i: int) -> bool:
    """Whether the sound before refs[i], past weak ones and with no pause, has its shape."""
    j = i - 1
    while j >= 0 and abs(refs[j].end - refs[j + 1].start) < 1e-9:
        if not refs[j].weak:
            return refs[j].viseme == refs[i].viseme
        j -= 1
    return False


def frame_peak(clip: Clip, viseme: str, start: float, end: float) -> float:
    """Best weight of `viseme` on the 30 fps frames of [start, end] shifted by the lead,
    widened to one frame period about its centre (a 30 ms sound falls between frames)."""
    centre, half = 0.5 * (start + end) - clip.lead_of(viseme), max(0.5 * (end - start), 0.5 / FPS)
    frames = np.arange(np.ceil((centre - half) * FPS - 1e-9), np.floor((centre + half) * FPS + 1e-9) + 1)
    return max((clip.track.value(viseme, f / FPS) for f in frames if f >= 0), default=0.0)


def vowels_shown(clip: Clip, refs: list[Ref]) -> list[bool]:
    """Per vowel of MIN_VOWEL_S or more (its first shape, for a glide): shown on a frame."""
    return [
        frame_peak(clip, r.viseme, *r.whole) >= VISIBLE
        for r in refs
        if r.viseme in VOWELS and not r.weak and r.part == 0 and r.whole[1] - r.whole[0] >= MIN_VOWEL_S
    ]


def first_consonant(clip: Clip, refs: list[Ref]) -> tuple[str, float] | None:
    """The first sound's viseme, when a consonant, and its best weight on the frames from
    the first up to the end of its sound (half a frame more, as frame_peak widens)."""
    if not refs or refs[0].weak or refs[0].viseme in VOWELS:
        return None
    last = int(np.floor((refs[0].end - clip.lead_of(refs[0].viseme) + 0.5 / FPS) * FPS + 1e-9))
    return refs[0].viseme, max(clip.track.value(refs[0].viseme, f / FPS) for f in range(max(last, 0) + 1))


def acoustic_start(clip: Clip, r: Ref) -> float:
    """Where the sound of a phoneme starts: its event, or for a stop after sound, where its
    closure silences the sound of the phoneme before (a vowel, or a quieter /v/ or /f/:
    the loudest of that one's time is the reference) before the release espeak's event marks."""
    if not r.stop or r.after < 0:
        return r.start
    back = min(0.12, r.start - 0.01 - r.after)  # windows inside the phoneme before
    times = r.start - 0.005 - np.arange(0.0, back + 1e-9, 0.0025)  # windows that end before the burst
    if len(times) < 2:
        return r.start
    level = levels_db(clip.audio, clip.rate, times, 0.01)
    quiet = level < level.max() - CLOSURE_DROP_DB
    if not quiet[0] or quiet.all():  # released from sound, or from a pause: the event it is
        return r.start
    return float(times[int(np.argmin(quiet)) - 1])


def levels_db(audio: np.ndarray, rate: int, times: np.ndarray, width: float) -> np.ndarray:
    """RMS level (dBFS) of `width` seconds of audio about each time."""
    energy = np.concatenate([[0.0], np.cumsum(audio.astype(np.float64) ** 2)])
    lo = np.clip(np.round((times - 0.5 * width) * rate).astype(int), 0, len(audio))
    hi = np.clip(np.round((times + 0.5 * width) * rate).astype(int), 0, len(audio))
    mean = (energy[hi] - energy[lo]) / np.maximum(hi - lo, 1)
    return 10.0 * np.log10(np.maximum(mean, 1e-12))


def onset_lead_ms(clip: Clip, r: Ref) -> float:
    """How long before its acoustic event a consonant's shape reaches half its peak (ms)."""
    k = IDX[r.viseme]
    s = span(clip, r, 0.03)
    s = slice(s.start, span(clip, r).stop)  # its peak before its own end (not the next /l/'s)
    i = s.start + int(np.argmax(clip.weights[s, k]))
    half = 0.5 * clip.weights[i, k]
    while i > 0 and half <= clip.weights[i - 1, k] <= clip.weights[i, k] + 1e-6:  # its own rise only
        i -= 1
    return 1000.0 * (acoustic_start(clip, r) - clip.grid[i])


def sync(res: Result, path: Path, refs: list[Ref]) -> None:
    """av_sync on the MP4, told the audio's phonemes (the transcript is known here), and on
    copies with the audio (and so its phonemes) shifted."""
    lumas, fps, audio, rate = av_sync.load(path)
    box = av_sync.find_mouth(lumas)
    mouth, motion = av_sync.mouth_signal(lumas, box), av_sync.motion_signal(lumas, box)
    said = [(r.start, r.end, r.viseme) for r in refs]
    try:
        offset, _, res.confidence, _ = av_sync.measure_signals(
            mouth, audio, rate, fps, motion=motion, phonemes=said
        )
    except av_sync.SyncError as exc:
        res.sync_error = str(exc)
        return
    res.lead_ms = -offset
    for shift_ms in SHIFTS_MS:  # the sound later by shift_ms: the mouth leads by that much more
        n = round(abs(shift_ms) * rate / 1000)
        moved = np.concatenate([np.zeros(n, audio.dtype), audio])[: len(audio)] if shift_ms > 0 else audio[n:]
        later = [(a + shift_ms / 1000, b + shift_ms / 1000, v) for a, b, v in said]
        try:
            got, _, confidence, _ = av_sync.measure_signals(
                mouth, moved, rate, fps, motion=motion, phonemes=later
            )
        except av_sync.SyncError:
            res.shift_errors_ms.append(float("inf"))
            res.shift_confidences.append(0.0)
            continue
        res.shift_errors_ms.append(abs(-got - res.lead_ms - shift_ms))
        res.shift_confidences.append(confidence)


# ---------------------------------------------------------------- jaw and loudness


@dataclass
class JawLoudness:
    correlation: float
    vowels: int
    mean_jaw: dict[int, float]
    """Per espeak volume: the mean jaw opening (ARKit jawOpen) at its vowels."""


def jaw_loudness(entries: list[Entry], config: dict) -> JawLoudness:
    """Each sentence at VOLUMES: the jaw opening at each open vowel's centre against the
    audio's level there (50 ms RMS, dB); Pearson's r over all of them."""
    rig = _stage("animator", "nurbs", model="head", tessellation=8).rig
    jaw = rig.index["jawOpen"]
    pairs: list[tuple[int, float, float]] = []
    for entry in entries:
        if entry.rate >= FAST_RATE:
            continue
        for volume in VOLUMES:
            clip = speak(entry, config, volume=volume)
            for r in reference(clip.phonemes):
                if r.viseme not in VOWELS or r.weak or r.part or r.whole[1] - r.whole[0] < 0.04:
                    continue
                centre = 0.5 * (r.start + r.end)
                values = clip.track.sample(centre - clip.lead_of(r.viseme))
                opening = rig.arkit_weights(dict(zip(clip.track.channels, values.tolist(), strict=True)))[jaw]
                level = levels_db(clip.audio, clip.rate, np.array([centre]), 0.05)[0]
                pairs.append((volume, float(opening), float(level)))
    data = np.array([(o, lv) for _, o, lv in pairs])
    r = float(np.corrcoef(data[:, 0], data[:, 1])[0, 1]) if len(data) > 2 else float("nan")
    means = {v: float(np.mean([o for vol, o, _ in pairs if vol == v])) for v in VOLUMES}
    return JawLoudness(r, len(pairs), means)


# ---------------------------------------------------------------- report


def pct(hits: int, total: int) -> str:
    return f"{100.0 * hits / total:5.1f}% ({hits}/{total})" if total else "  -"


def lipsync2_rows(results: list[Result], jaw: JawLoudness | None) -> list[tuple[str, str, str]]:
    fast = [v for r in results for v in r.vowels_fast]
    firsts = [r.first for r in results if r.first is not None]
    first_ok = sum(w >= (PP_CLOSED if v == "PP" else VISIBLE) for v, w in firsts)
    onsets: dict[str, list[float]] = {}
    for r in results:
        for viseme, lead in r.onsets:
            onsets.setdefault(viseme, []).append(lead)
    every = [x for xs in onsets.values() for x in xs]
    rows = []
    if jaw is not None:
        means = ", ".join(f"{v}: {m:.2f}" for v, m in jaw.mean_jaw.items())
        rows.append(
            (
                "jaw opening vs loudness, open vowels (r)",
                f"{jaw.correlation:.2f} over {jaw.vowels} vowels at volumes {'/'.join(map(str, VOLUMES))}"
                f" (mean jawOpen {means})",
                ">= 0.6",
            )
        )
    rows += [
        (
            f"vowels >= {MIN_VOWEL_S * 1000:.0f} ms shown at >= {FAST_RATE} wpm (frame >= 0.5)",
            pct(sum(fast), len(fast)),
            "100%",
        ),
        (
            "first consonant on the first frames (>= 0.5, PP >= 0.95)",
            pct(first_ok, len(firsts))
            + "; weakest "
            + ", ".join(f"{v} {w:.2f}" for v, w in sorted(firsts, key=lambda f: f[1])[:3]),
            "100%",
        ),
        (
            "consonant onsets lead, ms (median by class)",
            " ".join(f"{v} {statistics.median(xs):+.0f}" for v, xs in onsets.items() if xs),
            "median 20..40 each",
        ),
        (
            "consonants leading 0..60 ms",
            pct(sum(0.0 <= x <= 60.0 for x in every), len(every))
            + f"; late {sum(x < 0 for x in every)}, earliest {max(every, default=0):+.0f}, latest {min(every, default=0):+.0f}",
            "100%, none late",
        ),
    ]
    return rows


def table(results: list[Result], seconds: float, jaw: JawLoudness | None = None) -> str:
    pp = [c for r in results for c in r.pp]
    ff = [c for r in results for c in r.ff]
    rounded = [h for r in results for h in r.rounded]
    leads = [r.lead_ms for r in results if not r.sync_error]
    shifts = [e for r in results for e in r.shift_errors_ms]
    confident = [(e, c) for r in results for e, c in zip(r.shift_errors_ms, r.shift_confidences, strict=True)]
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
            "av_sync recovers +-40/100/200 ms shifts within 5 ms",
            pct(sum(e <= SHIFT_TOLERANCE_MS for e in shifts), len(shifts))
            + f"; {sum(e == float('inf') for e in shifts)} refused, worst answer off by "
            + f"{max([e for e in shifts if e != float('inf')], default=0.0):.1f} ms",
            "100%",
        ),
        (
            f"av_sync answers > {WRONG_MS:.0f} ms off at confidence >= 0.5",
            f"{sum(e > WRONG_MS and e != float('inf') and c >= 0.5 for e, c in confident)} of {len(confident)}",
            "0",
        ),
        *lipsync2_rows(results, jaw),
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
    jaw = jaw_loudness(entries, config) if args.synthesizer == "espeak" else None
    print(table(results, time.perf_counter() - started, jaw))
    return 0


if __name__ == "__main__":
    sys.exit(main())
