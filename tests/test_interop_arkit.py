"""ARKit curves from other tools drive the fitted head: Live Link Face CSV and MediaPipe
blendshapes readers (tests/data/arkit), their name mapping and checks, and the
`arkit-curves` mapper rendering a take with `animator.model=ict`."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from mimika.pipeline.audio import write_wav
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.runner import build_pipeline, run_offline
from mimika.pipeline.text import MarkedText
from mimika.plugins.interop.arkit import ICT_CHANNELS, ict_names
from mimika.plugins.interop.curves import load_curves
from mimika.plugins.interop.livelink import read_livelink
from mimika.plugins.interop.mediapipe import read_mediapipe

DATA = Path(__file__).parent / "data" / "arkit"
HEADER = "Timecode,BlendShapeCount,EyeBlinkLeft,JawOpen,BrowInnerUp,TongueOut,HeadYaw"


def test_names_map_to_ict():
    assert ict_names("EyeBlinkLeft") == ("eyeBlink_L",)  # Live Link's CamelCase
    assert ict_names("eyeBlinkRight") == ("eyeBlink_R",)  # MediaPipe's camelCase
    assert ict_names("JawOpen") == ("jawOpen",)
    assert ict_names("mouthSmile_L") == ("mouthSmile_L",)  # already ICT's
    assert ict_names("BrowInnerUp") == ("browInnerUp_L", "browInnerUp_R")  # one-sided in ARKit
    assert ict_names("cheekPuff") == ("cheekPuff_L", "cheekPuff_R")
    assert ict_names("TongueOut") == ("tongueOut",)  # the tongue target ICT lacks (tools/tongue.py)
    assert ict_names("_neutral") == ict_names("Frown") == ()
    arkit52 = {n for n in (DATA / "take.csv").read_text().splitlines()[0].split(",")[2:54]}
    mapped = {t for n in arkit52 for t in ict_names(n)}
    assert mapped == set(ICT_CHANNELS)  # every one of the head's 54 ARKit targets is reachable


def test_livelink_take():
    curves = read_livelink(DATA / "take.csv")
    assert len(curves.times) == 72 and curves.times[0] == 0.0
    assert np.all(np.diff(curves.times) > 0)
    # 60 fps guessed from frame numbers up to 59; HH:MM:SS:FF.fff with the fraction of a frame
    assert curves.times[1] == pytest.approx((1 + 0.037) / 60)
    assert curves.duration == pytest.approx(1.0 + (59 + 0.627) / 60 - 48 / 60)
    peak = int(np.argmax(curves.weights["jawOpen"]))
    assert curves.weights["jawOpen"][peak] == 1.0 and curves.times[peak] == pytest.approx(0.6055, abs=1e-3)
    assert np.all(curves.weights["browInnerUp_R"] == 0.25)  # BrowInnerUp sets both sides
    assert "HeadYaw" not in curves.weights and len(curves.weights) == 54
    assert read_livelink(DATA / "take.csv", fps=120.0).duration < curves.duration  # a told rate wins
    with pytest.raises(ConfigError, match=r"take\.csv:2: frame 48 at 30 fps"):
        read_livelink(DATA / "take.csv", fps=30.0)


def test_mediapipe_json_lines_and_python_list(caplog):
    curves = read_mediapipe(DATA / "face.blendshapes.jsonl")
    assert len(curves.times) == 31 and curves.times[0] == 0.0  # relative to the first frame
    assert curves.duration == pytest.approx(1.0)
    assert sorted(curves.weights) == [
        "browInnerUp_L", "browInnerUp_R", "eyeBlink_L", "jawOpen", "mouthSmile_R",
    ]  # fmt: skip
    assert curves.weights["jawOpen"].max() == 1.0
    listed = read_mediapipe(DATA / "python.blendshapes.json")  # category_name, per-face lists
    assert listed.times.tolist() == [0.0, 0.04, 0.08]  # the frame with no face is skipped
    assert listed.weights["jawOpen"].tolist() == [0.0, 1.0, 0.5]
    assert load_curves(DATA / "python.blendshapes.json").weights.keys() == {"jawOpen"}


def test_unknown_channel_is_ignored_with_one_warning(tmp_path, caplog):
    path = tmp_path / "take.csv"
    path.write_text("Timecode,JawOpen,Grimace,Smirk\n00:00:00:00.000,0.5,1,1\n00:00:01:00.000,1,1,1\n")
    with caplog.at_level(logging.WARNING, logger="mimika.plugins.interop"):
        curves = read_livelink(path)
    assert list(curves.weights) == ["jawOpen"]
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 1 and "Grimace, Smirk" in warnings[0], warnings


@pytest.mark.parametrize(
    ("row2", "message"),
    [
        ("00:00:00:02.000,52,1.5,0,0,0,0", ":3: EyeBlinkLeft is 1.5, outside 0..1"),
        ("00:00:00:02.000,52,nan,0,0,0,0", ":3: EyeBlinkLeft must be a finite number"),
        ("00:00:00:02.000,52,0,-0.2,0,0,0", ":3: JawOpen is -0.2, outside 0..1"),
        ("00:00:00:00.500,52,0,0,0,0,0", ":3: out of order"),
        ("00:00:0x:02.000,52,0,0,0,0,0", ":3: timecode '00:00:0x:02.000' is not HH:MM:SS:FF.fff"),
        ("00:00:00:02.000,52,0,0", ":3: 4 columns, the header has 7"),
        ("00:00:00:02.000,52,oops,0,0,0,0", ":3: EyeBlinkLeft must be a number, got 'oops'"),
    ],
)
def test_livelink_bad_rows(tmp_path, row2, message):
    path = tmp_path / "take.csv"
    path.write_text(f"{HEADER}\n00:00:00:01.000,52,0,0.2,0,0,0\n{row2}\n")
    with pytest.raises(ConfigError) as err:
        read_livelink(path)
    assert f"{path}{message}" in str(err.value) and "\n" not in str(err.value)


def test_livelink_rounding_is_clipped_and_header_checked(tmp_path):
    path = tmp_path / "take.csv"
    path.write_text(f"{HEADER}\n00:00:00:01.000,52,1.0004,-0.0002,0,0,0\n")
    curves = read_livelink(path)
    assert curves.weights["eyeBlink_L"][0] == 1.0 and curves.weights["jawOpen"][0] == 0.0
    path.write_text("Time,JawOpen\n0,1\n")
    with pytest.raises(ConfigError, match=r"take\.csv:1: expected a header starting with Timecode"):
        read_livelink(path)


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        (['{"timestamp_ms": 0, "blendshapes": [{"categoryName": "jawOpen", "score": 2}]}'], ":1: jawOpen is 2"),
        (['{"timestamp_ms": 0, "blendshapes": [{"categoryName": "jawOpen", "score": NaN}]}'], ":1: jawOpen must be a finite"),
        (
            ['{"timestamp_ms": 50, "blendshapes": [{"categoryName": "jawOpen", "score": 0}]}', "",
             '{"timestamp_ms": 10, "blendshapes": [{"categoryName": "jawOpen", "score": 0}]}'],
            ":3: out of order",
        ),
        (['{"timestamp_ms": -5, "blendshapes": [{"categoryName": "jawOpen", "score": 0}]}'], ":1: timestamp_ms is negative"),
        (['{"timestamp_ms": 0, "blendshapes": [{"categoryName": "jawOpen"}]}'], ":1: blendshape jawOpen has no score"),
        (['{"blendshapes": [{"categoryName": "jawOpen", "score": 0}]}'], ":1: frame has no timestamp_ms"),
        (['{"timestamp_ms": 0, "blendshapes": [{"categoryName": "jawOpen", "score": 0}]'], ":1: invalid JSON"),
        (['{"timestamp_ms": 1e12, "blendshapes": [{"categoryName": "jawOpen", "score": 0}]}'], ":1: timestamp_ms"),
        (['{"timestamp_ms": 0, "blendshapes": ' + "[" * 3000], ":1: JSON nested too deeply"),
        (["[" * 3000], ":1: JSON nested too deeply"),
    ],
)  # fmt: skip
def test_mediapipe_bad_frames(tmp_path, lines, message):
    path = tmp_path / "face.blendshapes.jsonl"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError) as err:
        read_mediapipe(path)
    assert f"{path}{message}" in str(err.value) and "\n" not in str(err.value)


def test_limits_apply(tmp_path, monkeypatch):
    monkeypatch.setenv("MIMIKA_MAX_EVENTS", "10")
    with pytest.raises(ConfigError, match="more than 10 events"):
        read_livelink(DATA / "take.csv")
    monkeypatch.setenv("MIMIKA_MAX_FILE_BYTES", "1000")
    with pytest.raises(ConfigError, match=r"face\.blendshapes\.jsonl"):
        read_mediapipe(DATA / "face.blendshapes.jsonl")


def _pipeline(tmp_path: Path, *extra: str):
    shutil.copy(DATA / "take.csv", tmp_path / "take.csv")
    overrides = [
        "synthesizer.use=replay", "synthesizer.transcript=take.csv", *extra,
        "mapper.use=arkit-curves", "mapper.path=take.csv", "animator.model=ict",
        "animator.tessellation=24", "renderer.use=null",
    ]  # fmt: skip
    return build_pipeline("default", overrides, base_dir=tmp_path)


def test_render_take_opens_the_mouth(tmp_path):
    pipeline = _pipeline(tmp_path)
    try:
        result = run_offline(pipeline, MarkedText.plain(""))
        assert result.duration == pytest.approx(pipeline.mapper.duration)  # the take's length, no audio
        assert result.frames == 36
        track = pipeline.mapper.track
        peak = 0.6055
        assert track.value("jawOpen", peak) == pytest.approx(1.0, abs=0.02)
        animator = pipeline.animator
        neutral, opened = animator.mesh_at(0.0), animator.mesh_at(peak)
        lowered = [
            float((b[:, 1] - a[:, 1]).min()) for a, b in zip(neutral.vertices, opened.vertices, strict=True)
        ]
        raised = [
            float((b[:, 1] - a[:, 1]).max()) for a, b in zip(neutral.vertices, opened.vertices, strict=True)
        ]
        assert min(lowered) < -0.01, lowered  # the chin and lower lip drop by over a centimetre
        assert max(raised) < 0.5 * -min(lowered), raised  # nothing rises as far: it is the jaw
        assert animator.weights_at(peak)["jawOpen"] == pytest.approx(1.0, abs=0.02)
    finally:
        pipeline.close()


def test_render_take_with_audio(tmp_path):
    write_wav(tmp_path / "take.wav", np.zeros(22050 * 2, np.float32), 22050)
    pipeline = _pipeline(tmp_path, "synthesizer.audio=take.wav")
    try:
        result = run_offline(pipeline, MarkedText.plain(""))
    finally:
        pipeline.close()
    assert result.duration == pytest.approx(2.0) and result.audio is not None  # the WAV's length
