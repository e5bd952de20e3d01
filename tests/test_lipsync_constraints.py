"""Lip-sync constraints on real sentences: every p/b/m closes for 40 ms centred on its sound
(espeak at two rates, a replayed ARPAbet transcript, Rhubarb visemes), every f/v reaches
FF, no shape is lost, and the mouth leads the sound on a rendered MP4 (tools/av_sync.py,
which must also recover an audio shift it is given, or say it cannot)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mimika.pipeline import visemes as sets
from mimika.pipeline.audio import concat_chunks
from mimika.pipeline.events import AudioChunk, Event, Phoneme, Viseme
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import AudioTrack, Scene
from mimika.plugins.visemes.mapper import VisemeMapper

ROOT = Path(__file__).resolve().parent.parent
QUIET = {"blink": False, "gaze": False, "head_motion": False, "breathing": False}
SENTENCES = [
    "Peter Piper picked a peck of pickled peppers. Bob bought my big blue map, maybe.",
    "Five vivid violets fell from the van. Think about those three things.",
]
MIN_CLOSED = 0.04


def speak(text: str, rate: int = 170) -> tuple[list[Event], np.ndarray, int, float]:
    cls = load_registry().get("synthesizer", "espeak").factory
    synth = cls(cls.Config(voice="en-us", rate=rate))
    items = list(synth.synthesize(text))
    synth.close()
    chunks = [i for i in items if isinstance(i, AudioChunk)]
    audio = concat_chunks(chunks)
    events = sorted((i for i in items if not isinstance(i, AudioChunk)), key=lambda e: e.start)
    return events, audio, chunks[0].sample_rate, len(audio) / chunks[0].sample_rate


def closed_span(track, viseme: str, centre: float, level: float) -> tuple[float, float]:
    """The run of `level` or more around `centre`, at 1 ms (empty if not closed there)."""
    if track.value(viseme, centre) < level:
        return centre, centre
    lo = hi = centre
    while track.value(viseme, lo - 0.001) >= level:
        lo -= 0.001
    while track.value(viseme, hi + 0.001) >= level:
        hi += 0.001
    return lo, hi


def assert_closures(track, lips: list[tuple[str, float, float]], lead: float) -> None:
    """Each (viseme, start, end) closes for MIN_CLOSED, around its shifted centre, and at a
    30 and a 60 fps frame."""
    assert lips
    for viseme, start, end in lips:
        level = 0.95 if viseme == "PP" else 0.9
        centre = max(0.5 * (start + end) - lead, 0.5 * MIN_CLOSED)  # a /p/ at 0 closes from 0
        lo, hi = closed_span(track, viseme, centre, level)
        assert hi - lo >= MIN_CLOSED - 1e-3, (viseme, start, end, lo, hi)
        for fps in (30, 60):
            frames = np.arange(np.ceil(lo * fps), np.floor(hi * fps) + 1) / fps
            assert any(track.value(viseme, t) >= level for t in frames), (viseme, start, fps)


def lips_of(events: list[Event]) -> list[tuple[str, float, float]]:
    out = []
    for e in events:
        if isinstance(e, Phoneme):
            name = sets.phoneme_to_viseme(e.symbol, e.alphabet)
            if name in ("PP", "FF"):
                out.append((name, e.start, e.end))
        elif isinstance(e, Viseme) and sets.viseme_from_name(e.name) in ("PP", "FF"):
            out.append((sets.viseme_from_name(e.name), e.start, e.end))
    joined: list[tuple[str, float, float]] = []  # "Bob bought": /b b/ is one closure
    for viseme, start, end in out:
        if joined and joined[-1][0] == viseme and abs(joined[-1][2] - start) < 1e-9:
            joined[-1] = (viseme, joined[-1][1], end)
        else:
            joined.append((viseme, start, end))
    return joined


@pytest.mark.parametrize("rate", [170, 230])
@pytest.mark.parametrize("text", SENTENCES)
def test_every_bilabial_and_labiodental_closes_for_40_ms(text: str, rate: int) -> None:
    """espeak's /p/ lasts ~33 ms (~25 at rate 230): the closure reaches into its neighbours
    (the old mapper closed for ~20 ms, and 10 of 48 p/b/m had no closed frame at 30 fps)."""
    events, _, _, end = speak(text, rate)
    mapper = VisemeMapper(VisemeMapper.Config(**QUIET))
    track = mapper.map(events, end)
    assert_closures(track, lips_of(events), mapper.config.lead)


def test_replayed_transcripts_close_too() -> None:
    """ARPAbet phonemes (a replayed transcript) and Rhubarb mouth shapes, 30 ms each."""
    arpabet = [Phoneme(0.0, 0.2, "sil", "arpabet"), Phoneme(0.2, 0.23, "P", "arpabet")]
    arpabet += [Phoneme(0.23, 0.33, "AA1", "arpabet"), Phoneme(0.33, 0.36, "F", "arpabet")]
    arpabet += [Phoneme(0.36, 0.39, "M", "arpabet"), Phoneme(0.39, 0.5, "IY1", "arpabet")]
    arpabet.append(Phoneme(0.5, 0.8, "sil", "arpabet"))
    rhubarb = [Viseme(0.0, 0.2, "X"), Viseme(0.2, 0.23, "A"), Viseme(0.23, 0.3, "D")]
    rhubarb += [Viseme(0.3, 0.33, "G"), Viseme(0.33, 0.45, "C"), Viseme(0.45, 0.8, "X")]
    for events in (arpabet, rhubarb):
        mapper = VisemeMapper(VisemeMapper.Config(**QUIET))
        track = mapper.map(events, 0.8)
        assert_closures(track, lips_of(events), mapper.config.lead)


def test_streaming_keeps_the_closures() -> None:
    """The live path feeds events one at a time and reads keys as they come."""
    events, _, _, end = speak(SENTENCES[0], 230)
    mapper = VisemeMapper(VisemeMapper.Config(**QUIET))
    for e in events:
        mapper.feed(e)
        mapper.advance(e.end)
    mapper.finish(end)
    assert_closures(mapper.track, lips_of(events), mapper.config.lead)


def test_things_and_those_show_th() -> None:
    """The old hold merged every TH of this sentence away."""
    events, _, _, end = speak("Think about those three things.")
    mapper = VisemeMapper(VisemeMapper.Config(**QUIET))
    track = mapper.map(events, end)
    lead = mapper.config.lead
    th = [e for e in events if isinstance(e, Phoneme) and sets.phoneme_to_viseme(e.symbol) == "TH"]
    assert len(th) == 4
    for e in th:
        peak = max(track.value("TH", t) for t in np.arange(e.start, e.end, 0.002) - lead)
        assert peak >= 0.5, (e, peak)


def load_av_sync():
    spec = importlib.util.spec_from_file_location("av_sync", ROOT / "tools" / "av_sync.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["av_sync"] = module
    spec.loader.exec_module(module)
    return module


def render_sentence(text: str, path: Path) -> Path:
    """`text` rendered to a small MP4 with the default head and mapper (idle life off)."""
    events, audio, rate, end = speak(text)
    track = VisemeMapper(VisemeMapper.Config(**QUIET)).map(events, end)
    registry = load_registry()
    animator_cls = registry.get("animator", "nurbs").factory
    renderer_cls = registry.get("renderer", "video").factory
    animator = animator_cls(animator_cls.Config(model="head", tessellation=48))
    renderer = renderer_cls(renderer_cls.Config(path=path, size=(160, 160), fps=30))
    animator.bind(track)
    frames = int(np.ceil(end * 30))
    renderer.open(Scene(parts=animator.topology(), duration=frames / 30, audio=AudioTrack(audio, rate)))
    for i in range(frames):
        renderer.draw(animator.mesh_at(i / 30), i / 30)
    renderer.close()
    return path


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("lipsync") / "clip.mp4"
    return render_sentence("Please buy a pound of plums before five. How now, brown cow?", path)


def test_the_mouth_leads_the_sound_on_a_rendered_clip(rendered: Path) -> None:
    """Measured in pixels against the audio: mouth first by 0-60 ms (the old mapper: -10 ms median)."""
    result = load_av_sync().measure(rendered)
    print(f"mouth leads by {result.lead_ms:+.1f} ms, confidence {result.confidence:.2f}")
    assert 0.0 <= result.lead_ms <= 60.0, result


@pytest.mark.parametrize(
    "shift_ms",
    [
        pytest.param(
            -100.0,
            marks=pytest.mark.xfail(
                reason="issue 29 item 5, open: on this clip av_sync answers 9 ms off (with or "
                "without the phones pocketsphinx hears); the bench, told the audio's phonemes, "
                "recovers it",
                strict=False,
            ),
        ),
        -40.0,
        40.0,
        100.0,
    ],
)
def test_av_sync_recovers_a_shifted_audio_within_5_ms(
    rendered: Path, tmp_path: Path, shift_ms: float
) -> None:
    """The same picture with its audio samples moved by shift_ms (re-encoded, as a file):
    the measured lead moves by exactly that much."""
    shifted = tmp_path / "shifted.mp4"
    if shift_ms > 0:  # later sound: pad its start
        audio_filter = f"adelay={shift_ms:g}:all=1"
    else:
        audio_filter = f"atrim=start={-shift_ms / 1000:g},asetpts=PTS-STARTPTS"
    subprocess.run(
        ["ffmpeg", "-v", "error", "-y", "-i", str(rendered), "-map", "0:v", "-map", "0:a", "-c:v", "copy",
         "-af", audio_filter, "-c:a", "aac", "-b:a", "128k", str(shifted)],
        check=True,
    )  # fmt: skip
    av_sync = load_av_sync()
    base, moved = av_sync.measure(rendered), av_sync.measure(shifted)
    assert abs(moved.lead_ms - base.lead_ms - shift_ms) <= 5.0, (base, moved)


def test_av_sync_says_so_instead_of_guessing(rendered: Path, tmp_path: Path, capsys) -> None:
    """Audio from another moment (reversed): no offset explains it, so an error, exit 2."""
    other = tmp_path / "reversed.mp4"
    subprocess.run(
        ["ffmpeg", "-v", "error", "-y", "-i", str(rendered), "-map", "0:v", "-map", "0:a", "-c:v", "copy",
         "-af", "areverse", "-c:a", "aac", str(other)],
        check=True,
    )  # fmt: skip
    av_sync = load_av_sync()
    with pytest.raises(av_sync.SyncError, match="no reliable offset"):
        av_sync.measure(other)
    assert av_sync.main([str(other)]) == 2
    err = capsys.readouterr().err
    assert "reversed.mp4: no reliable offset" in err and "Traceback" not in err


def test_av_sync_does_not_guess_on_rounded_speech(tmp_path: Path) -> None:
    """The mouth's dark area alone follows loudness poorly when the lips are rounded: on this
    clip it answered a lead of -224 ms at confidence 0.53. With the movement cue the answer
    is in range or an error."""
    path = render_sentence("What do you think of my new shoes?", tmp_path / "rounded.mp4")
    av_sync = load_av_sync()
    try:
        result = av_sync.measure(path)
    except av_sync.SyncError:
        return
    assert 0.0 <= result.lead_ms <= 60.0, result
