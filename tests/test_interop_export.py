"""Exports: channel weights as CSV, Rhubarb cues from phonemes, export_run by extension,
and `mimika export` on the real command line."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import pytest

from mimika.pipeline.channels import EXPRESSIONS, VISEMES
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.events import Phoneme, Viseme
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.track import FaceTrack
from mimika.pipeline.transcript import Transcript, read_transcript
from mimika.plugins.interop import builtin_formats, export_run, write_channel_csv

DATA = Path(__file__).parent / "data" / "interop"
FORMATS = builtin_formats()


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_channel_csv_samples_the_track_at_each_frame(tmp_path):
    track = FaceTrack(["aa", "PP", "joy", "blink", "gaze_x"])
    track.add_keys("aa", [0.0, 0.5], [0.0, 1.0])
    track.add_keys("joy", [0.25, 0.75], [1.0, 0.0])
    track.add_key("gaze_x", 0.0, -0.1)
    path = tmp_path / "w.csv"
    write_channel_csv(track, path, fps=10, duration=1.0)
    table = rows(path)
    header = list(table[0])
    assert header[: 1 + len(VISEMES)] == ["time", *VISEMES]
    assert header[1 + len(VISEMES) : 1 + len(VISEMES) + len(EXPRESSIONS)] == list(EXPRESSIONS)
    assert header[-2:] == ["blink", "gaze_x"]
    assert len(table) == 11  # t = 0.0, 0.1, ... 1.0
    assert [float(r["time"]) for r in table] == pytest.approx([i / 10 for i in range(11)])
    assert [float(r["aa"]) for r in table[:6]] == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    assert float(table[5]["joy"]) == pytest.approx(0.5)
    assert {r["sil"] for r in table} == {"0.0000"}  # a channel the track lacks
    assert float(table[3]["gaze_x"]) == pytest.approx(-0.1)


def test_channel_csv_rejects_bad_fps(tmp_path):
    with pytest.raises(ConfigError, match="fps must be a positive number"):
        write_channel_csv(FaceTrack(["aa"]), tmp_path / "w.csv", fps=0, duration=1.0)


def mfa() -> Transcript:
    return FORMATS["textgrid"].read(DATA / "hello_mfa.TextGrid")


def test_phonemes_export_to_rhubarb_letters(tmp_path):
    path = tmp_path / "hello.tsv"
    export_run(mfa(), None, path, 30.0, None)
    lines = [line.split("\t") for line in path.read_text().splitlines()]
    # HH kk:B, AH0 aa:D, L nn:H, OW1 oh+ou:E F, W ou:F (merged), ER1 RR:E, L H, D DD:B, rest X
    assert [shape for _t, shape in lines] == ["X", "B", "D", "H", "E", "F", "E", "H", "B", "X", "X"]
    assert [float(t) for t, _ in lines][:4] == [0.0, 0.12, 0.19, 0.26]
    assert float(lines[-1][0]) == 1.05


def test_export_json_is_rhubarb_json(tmp_path):
    path = tmp_path / "hello.json"
    export_run(mfa(), None, path, 30.0, None)
    data = json.loads(path.read_text())
    assert data["metadata"]["duration"] == 1.05
    cues = data["mouthCues"]
    assert cues[0] == {"start": 0.0, "end": 0.12, "value": "X"}
    assert all(a["end"] == b["start"] for a, b in itertools.pairwise(cues))
    back = FORMATS["rhubarb-json"].read(path)
    assert back.events[1] == Viseme(0.12, 0.19, "DD")  # B reads back as its main viseme


def test_export_jsonl_is_the_project_format(tmp_path):
    path = tmp_path / "hello.jsonl"
    export_run(mfa(), None, path, 30.0, load_registry())
    again = read_transcript(path)
    assert again.events == mfa().events
    assert again.alphabet == "arpabet"


@pytest.mark.parametrize("name", ["out.TextGrid", "out.pho", "out.marks", "out.azure.json", "out.xml"])
def test_export_to_other_formats_by_extension(tmp_path, name):
    path = tmp_path / name
    export_run(mfa(), None, path, 30.0, load_registry())
    back = {n: f for n, f in FORMATS.items()}
    from mimika.pipeline.transcript import pick_format

    read = pick_format(path, back).read(path)
    assert read.events
    if name.endswith((".TextGrid", ".pho")):
        assert [e.symbol for e in read.events if isinstance(e, Phoneme)][:3] == ["HH", "AH0", "L"]


def test_export_csv_without_a_track_runs_the_visemes_mapper(tmp_path):
    path = tmp_path / "hello.csv"
    export_run(mfa(), None, path, 100.0, load_registry())
    table = rows(path)
    assert len(table) == 106  # 0 .. 1.05 s at 100 fps
    mid_ow = table[40]  # t = 0.40 s, inside OW1 (0.33-0.46)
    visemes = {name: float(mid_ow[name]) for name in VISEMES}
    assert max(visemes, key=visemes.get) in ("oh", "ou")
    assert float(table[0]["sil"]) > 0.9
    assert sum(visemes.values()) == pytest.approx(1.0, abs=0.05)


def test_export_unknown_extension_and_missing_folder(tmp_path):
    with pytest.raises(ConfigError, match=r"cannot tell what to export by this extension \(known: .*\.csv"):
        export_run(mfa(), None, tmp_path / "out.mp3", 30.0, None)
    with pytest.raises(ConfigError, match="does not exist"):
        export_run(mfa(), None, tmp_path / "nope" / "out.json", 30.0, None)


def test_mimika_export_command(tmp_path, mimika):
    result = mimika(
        "export", "--transcript", str(DATA / "hello_mfa.TextGrid"), "-o", "hello.json", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    assert "wrote hello.json" in result.stderr
    assert json.loads((tmp_path / "hello.json").read_text())["mouthCues"][1]["value"] == "B"
    result = mimika(
        "export", "--transcript", str(DATA / "bonjour.pho"), "-o", "b.csv", "--fps", "25", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    assert len(rows(tmp_path / "b.csv")) == 19  # 0 .. 0.72 s at 25 fps


def test_mimika_export_bad_input_is_one_line_exit_2(tmp_path, mimika):
    bad = tmp_path / "bad.json"
    bad.write_text('{"mouthCues": [\n{"start": 0, "end": 1, "value": "Q"}]}')
    result = mimika("export", "--transcript", str(bad), "-o", "x.tsv", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"mimika: error: {bad}:2: Rhubarb mouth shape must be one of A-H or X, not 'Q'"
    ]
    result = mimika("export", "--transcript", str(bad), "-o", "x.tsv", "--format", "rubarb", cwd=tmp_path)
    assert result.returncode == 2
    assert "unknown transcript format 'rubarb'" in result.stderr


def test_output_format_by_name_overrides_the_extension(tmp_path):
    path = tmp_path / "cues.txt"
    export_run(mfa(), None, path, 30.0, load_registry(), format_name="rhubarb-tsv")
    assert path.read_text().splitlines()[1] == "0.120\tB"
    with pytest.raises(ConfigError, match=r"cannot write transcript format 'nope' \(writable: azure-visemes"):
        export_run(mfa(), None, path, 30.0, load_registry(), format_name="nope")


def test_exports_are_atomic_and_readable_by_others(tmp_path):
    for name in ("a.json", "a.csv", "a.TextGrid"):
        export_run(mfa(), None, tmp_path / name, 30.0, load_registry())
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "a.TextGrid",
        "a.csv",
        "a.json",
    ]  # no temp files left


def test_polly_export_gives_words_byte_offsets(tmp_path):
    from mimika.pipeline.events import Word

    path = tmp_path / "m.marks"
    unplaced = Transcript(events=(Word(0.0, 0.2, "naïve"), Word(0.3, 0.5, "día")))  # no text, no offsets
    for transcript in (mfa(), unplaced):
        export_run(transcript, None, path, 30.0, None)
        marks = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]
        words = [m for m in marks if m["type"] == "word"]
        assert words, marks
        text = FORMATS["polly"].read(path).text.encode("utf-8")
        for mark in words:
            assert text[mark["start"] : mark["end"]].decode("utf-8") == mark["value"]
    assert [(w["start"], w["end"]) for w in words] == [(0, 6), (7, 11)]  # bytes: ï and í take two


def test_mimika_export_with_audio_makes_a_replayable_transcript(tmp_path, mimika):
    import numpy as np

    from mimika.pipeline.audio import write_wav

    write_wav(tmp_path / "speech.wav", np.zeros(8000, np.float32), 16000)
    result = mimika("export", "--transcript", str(DATA / "hello_mfa.TextGrid"), "--audio", "speech.wav",
                    "-o", "speech.jsonl", cwd=tmp_path)  # fmt: skip
    assert result.returncode == 0, result.stderr
    again = read_transcript(tmp_path / "speech.jsonl")
    assert again.audio_path == tmp_path / "speech.wav"
    assert again.sample_rate == 16000
    result = mimika("export", "--transcript", str(DATA / "hello_mfa.TextGrid"), "--audio", "nope.wav",
                    "-o", "x.jsonl", cwd=tmp_path)  # fmt: skip
    assert result.returncode == 2 and "nope.wav" in result.stderr
