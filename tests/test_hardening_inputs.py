"""Hostile or damaged inputs (issue 12): each is refused by its reader in one line that
names the file and what is wrong, before anything is sized by it."""

from __future__ import annotations

import json
import os
import resource
import stat
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mimika.pipeline.audio import read_wav, wav_info, write_wav
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.stages import BuildContext
from mimika.pipeline.text import TextError, parse_marked_text
from mimika.pipeline.transcript import load_transcript, read_transcript
from mimika.plugins.assistant.handshake import check_binding
from mimika.plugins.core.replay import ReplaySynthesizer
from mimika.plugins.interop import builtin_formats

FORMATS = builtin_formats()
HEADER = {"format": "mimika-transcript", "version": 1, "sample_rate": 16000}


def jsonl(path: Path, header: dict, *events: dict) -> Path:
    path.write_text("\n".join(json.dumps(x) for x in (header, *events)) + "\n")
    return path


# --- 1. durations that would size arrays ---------------------------------------------------

HUGE = [
    ("big.tsv", "0.00\tX\n0.09\tC\n100000.0\tX\n", 3),
    ("a.azure.json", '[{"audioOffset": 0, "visemeId": 0},\n{"audioOffset": 1e14, "visemeId": 1}]', 2),
    ("a.marks", '{"time":0,"type":"viseme","value":"p"}\n{"time":99999999999,"type":"viseme","value":"t"}', 2),
    ("a.pho", "a 100\nb 99999999999\n", 2),
    ("a.json", '{"metadata": {"duration": 100000},\n"mouthCues": [{"start": 0, "end": 1, "value": "A"}]}', 1),
    ("a.xml", "<rhubarbResult><metadata>\n<duration>100000</duration></metadata></rhubarbResult>", 2),
    ("a.TextGrid", 'File type = "ooTextFile"\nObject class = "TextGrid"\nxmin = 0\nxmax = 1e9\n', 4),
]  # fmt: skip


@pytest.mark.parametrize("name, content, line", HUGE)
def test_a_time_past_the_media_limit_is_refused_by_the_reader(tmp_path, name, content, line):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(ConfigError, match=rf"{name}:{line}: .*past the media limit of 3600 s"):
        load_transcript(path, FORMATS)


def test_a_jsonl_event_or_header_past_the_media_limit_is_refused(tmp_path):
    late = {"type": "phoneme", "start": 0, "end": 1e6, "symbol": "a"}
    with pytest.raises(ConfigError, match=r"t.jsonl:2: phoneme event's end .* past the media limit"):
        read_transcript(jsonl(tmp_path / "t.jsonl", HEADER, late))
    with pytest.raises(ConfigError, match=r"t.jsonl:1: duration .* past the media limit"):
        read_transcript(jsonl(tmp_path / "t.jsonl", {**HEADER, "duration": 1e6}))


def test_the_media_limit_follows_its_environment_variable(tmp_path, monkeypatch):
    path = tmp_path / "a.tsv"
    path.write_text("0.00\tX\n0.09\tC\n20.0\tX\n")
    assert load_transcript(path, FORMATS).end_time() == 20.0
    monkeypatch.setenv("MIMIKA_MAX_MEDIA_SECONDS", "10")
    with pytest.raises(ConfigError, match=r"a.tsv:3: .*media limit of 10 s"):
        load_transcript(path, FORMATS)


@pytest.mark.parametrize("name, line", [("a.tsv", "{i}.0\tA"), ("a.pho", "a 10"), ("a.marks", "")])
def test_more_events_than_max_events_are_refused_while_reading(tmp_path, monkeypatch, name, line):
    monkeypatch.setenv("MIMIKA_MAX_EVENTS", "10")
    path = tmp_path / name
    if name == "a.marks":
        lines = [json.dumps({"time": i, "type": "viseme", "value": "p"}) for i in range(11)]
    else:
        lines = [line.format(i=i) for i in range(11)]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match=rf"{name}:11: more than 10 events"):
        load_transcript(path, FORMATS)


def test_render_of_the_three_line_file_is_one_line_and_quick(tmp_path, mimika):
    (tmp_path / "big.tsv").write_text("0.00\tX\n0.09\tC\n100000.0\tX\n")
    started = time.monotonic()
    result = mimika("render", "--transcript", "big.tsv", "--set", "renderer.use=null", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().endswith("big.tsv:3: start (100000 s) is past the media limit of 3600 s"
                                          " (set MIMIKA_MAX_MEDIA_SECONDS to raise it)"), result.stderr  # fmt: skip
    assert "Traceback" not in result.stderr
    assert time.monotonic() - started < 60


# --- 6 and 8. the transcript format as documented --------------------------------------------

BAD_LINES = [
    ({"type": "phoneme", "start": 0, "end": 1, "symbol": ["a"]}, r"'symbol' must be a string"),
    ({"type": "emotion", "start": 0, "name": ["joy"]}, r"'name' must be a string"),
    ({"type": "emotion", "start": 0, "name": "glee"}, r"unknown emotion 'glee'"),
    ({"type": "emotion", "start": 0, "name": "joy", "intensity": 1000}, r"'intensity' must be between 0 and 1"),
    ({"type": "viseme", "start": 0, "end": 1, "name": "XX"}, r"unknown viseme 'XX'"),
    ({"type": "word", "start": 0, "end": 1, "text": "a", "char_start": 1.5}, r"'char_start' must be a whole"),
    ({"type": ["phoneme"]}, r"unknown event type \['phoneme'\]"),
]  # fmt: skip


@pytest.mark.parametrize("event, message", BAD_LINES)
def test_event_fields_the_docs_do_not_allow_are_refused(tmp_path, event, message):
    with pytest.raises(ConfigError, match=rf"t.jsonl:2: .*{message}"):
        read_transcript(jsonl(tmp_path / "t.jsonl", HEADER, event))


@pytest.mark.parametrize(
    "header, message",
    [
        ({**HEADER, "version": True}, r"version: unsupported version True"),
        ({**HEADER, "duration": float("nan")}, r"duration: must be a finite number"),
        ({**HEADER, "duration": -1}, r"duration: is negative"),
        ({**HEADER, "text": ["a"]}, r"text: must be a string"),
        ({**HEADER, "audio": 5}, r"audio: must be the WAV's file name"),
    ],
)
def test_header_values_the_docs_do_not_allow_are_refused(tmp_path, header, message):
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps(header) + "\n")  # json writes nan as NaN, which it reads back
    with pytest.raises(ConfigError, match=rf"t.jsonl:1: {message}"):
        read_transcript(path)


def test_an_emotion_alias_reads_as_its_canonical_name(tmp_path):
    path = jsonl(tmp_path / "t.jsonl", HEADER, {"type": "emotion", "start": 0, "name": "smile"})
    assert read_transcript(path).events[0].name == "joy"


# --- 8. WAV files ------------------------------------------------------------------------

PCM_GUID = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"


def riff(rate: int, channels: int, bits: int, data: bytes, tag: int = 1, extensible: bool = False) -> bytes:
    """A WAV's bytes, written by hand so a test can state any header."""
    align = channels * bits // 8
    fmt = struct.pack("<HHIIHH", 0xFFFE if extensible else tag, channels, rate, rate * align, align, bits)
    if extensible:
        fmt += struct.pack("<HHI", 22, bits, 0) + struct.pack("<H", tag) + PCM_GUID
    body = (
        b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack("<I", len(data)) + data
    )
    return b"RIFF" + struct.pack("<I", len(body)) + body


def ramp(frames: int) -> np.ndarray:
    return np.linspace(-0.5, 0.5, frames, dtype=np.float64)


def pcm24(values: np.ndarray) -> bytes:
    ints = np.round(values * 8388608.0).astype("<i4")
    return b"".join(int(v).to_bytes(3, "little", signed=True) for v in ints)


@pytest.mark.parametrize(
    "make, bits, tag",
    [
        (lambda v: pcm24(v), 24, 1),
        (lambda v: v.astype("<f4").tobytes(), 32, 3),
        (lambda v: v.astype("<f8").tobytes(), 64, 3),
        (lambda v: np.round(v * 2147483648.0).astype("<i4").tobytes(), 32, 1),
    ],
)
@pytest.mark.parametrize("extensible", [False, True])
def test_24_bit_float_and_extensible_wavs_read_as_their_samples(tmp_path, make, bits, tag, extensible):
    values = ramp(400)
    path = tmp_path / "a.wav"
    path.write_bytes(riff(16000, 1, bits, make(values), tag, extensible))
    samples, rate = read_wav(path)
    assert rate == 16000 and samples.dtype == np.float32
    np.testing.assert_allclose(samples, values, atol=1e-6)


def test_eight_channels_are_averaged_to_mono(tmp_path):
    values = ramp(300)
    channels = np.stack(
        [values * (k % 2) for k in range(8)], axis=1
    )  # odd channels 1x, even 0: the mean is half
    path = tmp_path / "a.wav"
    path.write_bytes(riff(22050, 8, 16, np.round(channels * 32768).astype("<i2").tobytes(), 1, True))
    samples, _ = read_wav(path)
    np.testing.assert_allclose(samples, values / 2, atol=1e-4)


@pytest.mark.parametrize(
    "header, message",
    [
        (dict(rate=0), r"sample rate 0 Hz is outside 1000-384000 Hz"),
        (dict(rate=1), r"sample rate 1 Hz is outside"),
        (dict(rate=10_000_000), r"sample rate 10000000 Hz is outside"),
        (dict(bits=12), r"12-bit PCM WAV is not supported"),
        (dict(tag=2), r"format tag 0x0002 is not supported"),
        (dict(channels=0), r"0 channels is not supported"),
    ],
)
def test_wav_headers_out_of_range_are_refused_before_the_samples(tmp_path, header, message):
    spec = {"rate": 16000, "channels": 1, "bits": 16, "tag": 1, **header}
    path = tmp_path / "a.wav"
    path.write_bytes(riff(spec["rate"], spec["channels"], spec["bits"], b"\x00\x00" * 64, spec["tag"]))
    with pytest.raises(ConfigError, match=rf"a.wav: (WAV |a WAV with )?{message}"):
        read_wav(path)


def test_a_wav_of_endless_empty_chunks_is_refused(tmp_path):
    body = b"WAVE" + b"junk\x00\x00\x00\x00" * 5000
    path = tmp_path / "a.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    with pytest.raises(ConfigError, match=r"a.wav: not a usable WAV file \(more than 1000 chunks"):
        read_wav(path)


def test_a_wav_longer_than_the_media_limit_is_refused_from_its_header(tmp_path, monkeypatch):
    path = tmp_path / "a.wav"
    write_wav(path, np.zeros(16000 * 3, np.float32), 16000)
    monkeypatch.setenv("MIMIKA_MAX_MEDIA_SECONDS", "2")
    with pytest.raises(ConfigError, match=r"a.wav: the WAV \(3 s\) is past the media limit of 2 s"):
        wav_info(path)


def replay(path: Path, **config) -> ReplaySynthesizer:
    settings = ReplaySynthesizer.Config(transcript=str(path), **config)
    return ReplaySynthesizer(settings, BuildContext(registry=load_registry(), base_dir=path.parent))


def test_a_wav_shorter_than_its_transcript_is_refused(tmp_path):
    write_wav(tmp_path / "t.wav", np.zeros(8000, np.float32), 16000)  # 0.5 s
    phone = {"type": "phoneme", "start": 0.2, "end": 2.0, "symbol": "a"}
    path = jsonl(tmp_path / "t.jsonl", {**HEADER, "audio": "t.wav"}, phone)
    with pytest.raises(
        ConfigError, match=r"t.wav: the WAV lasts 0.50 s, but .*t.jsonl's events run to 2.00 s"
    ):
        replay(path)


def test_an_empty_wav_with_events_says_so(tmp_path):
    write_wav(tmp_path / "t.wav", np.zeros(0, np.float32), 16000)
    phone = {"type": "phoneme", "start": 0.0, "end": 0.5, "symbol": "a"}
    path = jsonl(tmp_path / "t.jsonl", {**HEADER, "audio": "t.wav"}, phone)
    with pytest.raises(ConfigError, match=r"t.wav: the WAV holds no samples, but .*t.jsonl has events"):
        replay(path)


def test_a_recorded_header_that_disagrees_with_its_wav_is_refused(tmp_path):
    write_wav(tmp_path / "t.wav", np.zeros(16000 * 7, np.float32), 16000)
    phone = {"type": "phoneme", "start": 0.0, "end": 0.5, "symbol": "a"}
    path = jsonl(tmp_path / "t.jsonl", {**HEADER, "audio": "t.wav", "duration": 1.12}, phone)
    with pytest.raises(
        ConfigError, match=r"t.jsonl: duration: the header says 1.12 s, but .*t.wav lasts 7.00 s"
    ):
        replay(path)
    jsonl(path, {**HEADER, "audio": "t.wav", "duration": 7.0}, phone)
    assert replay(path).duration == 7.0


# --- 11. paths inside received files ----------------------------------------------------------


@pytest.mark.parametrize("where", ["absolute", "dotdot"])
def test_a_transcript_names_no_wav_outside_its_folder(tmp_path, where):
    outside = tmp_path / "secret.wav"
    write_wav(outside, np.zeros(16000, np.float32), 16000)
    (tmp_path / "inbox").mkdir()
    name = str(outside) if where == "absolute" else "../secret.wav"
    path = jsonl(tmp_path / "inbox" / "t.jsonl", {**HEADER, "audio": name})
    with pytest.raises(
        ConfigError, match=r"t.jsonl: audio: .*secret.wav' is outside the transcript's folder"
    ):
        replay(path)
    assert len(replay(path, allow_outside_audio=True).audio) == 16000


def test_rhubarb_sound_file_outside_the_folder_needs_the_flag(tmp_path):
    outside = tmp_path / "elsewhere" / "other.wav"
    outside.parent.mkdir()
    write_wav(outside, np.zeros(16000, np.float32), 16000)
    (tmp_path / "inbox").mkdir()
    path = tmp_path / "inbox" / "r.json"
    cues = [{"start": 0, "end": 0.5, "value": "A"}]
    path.write_text(json.dumps({"metadata": {"soundFile": str(outside)}, "mouthCues": cues}))
    with pytest.raises(ConfigError, match=r"r.json: metadata.soundFile: .*other.wav' is outside"):
        replay(path)
    write_wav(tmp_path / "inbox" / "other.wav", np.zeros(8000, np.float32), 16000)  # the bare name, beside
    assert len(replay(path).audio) == 8000


def test_render_allow_outside_audio_flag(tmp_path, mimika):
    write_wav(tmp_path / "secret.wav", np.zeros(16000, np.float32), 16000)
    (tmp_path / "inbox").mkdir()
    jsonl(tmp_path / "inbox" / "t.jsonl", {**HEADER, "audio": "../secret.wav"})
    args = ["render", "--transcript", "inbox/t.jsonl", "--profile", "tone"]
    refused = mimika(*args, cwd=tmp_path)
    assert (
        refused.returncode == 2 and "audio: '" in refused.stderr and "--allow-outside-audio" in refused.stderr
    )
    allowed = mimika(*args, "--allow-outside-audio", cwd=tmp_path)
    assert allowed.returncode == 0, allowed.stderr
    assert "1.00 s of speech" in allowed.stderr


# --- 6, 7, 12. text ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, message",
    [
        ("Hello \x00 world", r"column 7: a NUL character"),
        ("Hi \udc80 there", r"column 4: byte 0x80 is not UTF-8 \(read as the lone surrogate U\+DC80\)"),
        ('{"say": "\ud800"}', r"column 10: U\+D800 is a lone surrogate"),
        (
            'a <break time="3000s"/> b <break time="700s"/>',
            r"column 27: the breaks add up to more than 3600 s",
        ),
    ],
)
def test_text_no_synthesizer_can_take_is_refused_at_parse_time(text, message):
    with pytest.raises(TextError, match=message):
        parse_marked_text(text)


def test_ten_megabytes_of_text_is_refused_before_parsing():
    started = time.process_time()
    with pytest.raises(TextError, match=r"text is more than 1,048,576 bytes"):
        parse_marked_text("word " * 2_000_000)
    assert time.process_time() - started < 1.0  # the parse itself takes seconds


@pytest.mark.parametrize(
    "content, message",
    [
        (b"before\x00after", "nul.txt: column 7: a NUL character"),
        (b"x" * (1024 * 1024 + 1), "nul.txt: more than 1,048,576 bytes; the limit is 1,048,576 (set MIMIKA_MAX_TEXT_BYTES"),
    ],
)  # fmt: skip
def test_text_file_with_a_nul_or_too_large_is_refused(tmp_path, mimika, content, message):
    (tmp_path / "nul.txt").write_bytes(content)
    result = mimika("render", "--text-file", "nul.txt", "--profile", "tone", cwd=tmp_path)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1


def test_text_file_dev_zero_is_refused(tmp_path, mimika):
    result = mimika("render", "--text-file", "/dev/zero", "--profile", "tone", cwd=tmp_path)
    assert result.returncode == 2 and "/dev/zero: more than 1,048,576 bytes" in result.stderr, result.stderr


@pytest.mark.parametrize("token", ["        ", " padded-token ", "token-with-newline\n"])
def test_a_whitespace_token_is_refused(token):
    with pytest.raises(ConfigError, match=r"--token: .*whitespace"):
        check_binding("0.0.0.0", token)
    check_binding("0.0.0.0", "a-good-token")


# --- 6. profiles and --set ---------------------------------------------------------------


def deep(levels: int) -> str:
    return "[" * levels + "]" * levels


def bomb() -> str:
    """Seven levels of aliases, each nine of the one before: 9**7 values from 8 short lines."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 8)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    "profile, overrides, message",
    [
        (f"renderer:\n  size: {deep(1200)}\n", (), r"deep.yaml: nested more than 100 levels deep"),
        ("renderer: {use: 'null'}\n", (f"renderer.size={deep(1200)}",), r"--set renderer.size: nested more than 100"),
        ("renderer: {use: 'null'}\n", ("renderer." + ".".join(["k"] * 1200) + "=1",), r"nested more than 100"),
        ("renderer: {use: 'null'}\n", ("renderer.fps=1e999",), r"renderer.fps: input should be a finite number"),
        ("renderer: {use: 'null'}\n", ("renderer.fps=1e-300",), r"renderer.fps: input should be greater than or equal to 1"),
        ("renderer: {use: 'null', fps: .nan}\n", (), r"deep.yaml: renderer.fps: input should be a finite number"),
        ("renderer: {use: window}\n", ("renderer.fps=1e-300",), r"renderer.fps: input should be greater than or equal to 1"),
        (bomb(), (), r"deep.yaml: more than 100,000 values \(YAML aliases"),
    ],
)  # fmt: skip
def test_profiles_too_deep_or_not_finite_are_one_line(tmp_path, profile, overrides, message):
    from mimika.pipeline.profile import load_profile

    path = tmp_path / "deep.yaml"
    path.write_text("extends: default\n" + profile)  # the other stages from the default profile
    with pytest.raises(ConfigError, match=message):
        load_profile(str(path), load_registry(), overrides)


def test_a_deep_profile_through_the_command_line_is_one_line(tmp_path, mimika):
    (tmp_path / "deep.yaml").write_text(f"renderer:\n  size: {deep(5000)}\n")
    result = mimika("check", "deep.yaml", cwd=tmp_path)
    assert (
        result.returncode == 2
        and result.stderr == "mimika: error: deep.yaml: nested more than 100 levels deep\n"
    )


def test_export_checks_the_limits_and_its_fps(tmp_path, mimika):
    (tmp_path / "big.tsv").write_text("0.00\tX\n0.09\tC\n100000.0\tX\n")
    result = mimika("export", "--transcript", "big.tsv", "-o", "out.csv", cwd=tmp_path)
    assert result.returncode == 2 and "big.tsv:3: start (100000 s) is past the media limit" in result.stderr
    (tmp_path / "ok.tsv").write_text("0.00\tX\n0.09\tC\n1.0\tX\n")
    for fps in ("1e9", "nan", "0.5"):
        result = mimika("export", "--transcript", "ok.tsv", "-o", "out.csv", "--fps", fps, cwd=tmp_path)
        assert result.returncode == 2 and "--fps must be between 1 and 1000" in result.stderr, result.stderr
    assert not (tmp_path / "out.csv").exists()


def test_a_command_line_byte_that_is_not_utf8_is_named(tmp_path, mimika):
    import os

    result = mimika("render", os.fsdecode(b"caf\xe9"), "--profile", "tone", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert (
        result.stderr
        == "mimika: error: text: column 4: byte 0xE9 is not UTF-8 (read as the lone surrogate U+DCE9)\n"
    )


def test_json_parsing_stops_at_the_event_limit_not_after_the_file(tmp_path, monkeypatch):
    monkeypatch.setenv("MIMIKA_MAX_EVENTS", "5")
    path = tmp_path / "a.azure.json"
    path.write_text("[" + ",".join(["{}"] * 2000) + "]")  # 1,029 objects pass; the parse stops there
    with pytest.raises(ConfigError, match=r"a.azure.json:1: more than 1,029 JSON objects"):
        load_transcript(path, FORMATS)
    (tmp_path / "c.json").write_text(
        '{"mouthCues": [], "x": [' + ",".join(["[]"] * 2000) + "]}"
    )  # lists count
    with pytest.raises(ConfigError, match=r"c.json:1: more than 1,029 JSON objects"):
        load_transcript(tmp_path / "c.json", FORMATS)
    path = tmp_path / "b.json"
    path.write_text('{"mouthCues": [], "x": [' + ",".join(["0"] * 2000) + "]}")
    with pytest.raises(ConfigError, match=r"b.json:1: more than 1,064 JSON numbers"):
        load_transcript(path, FORMATS)


def test_a_json_lines_line_is_one_flat_object(tmp_path):
    nested = {"type": "mark", "start": 0, "name": [{}] * 20}
    with pytest.raises(ConfigError, match=r"t.jsonl:2: more than 16 JSON objects on one line"):
        read_transcript(jsonl(tmp_path / "t.jsonl", HEADER, nested))
    line = json.dumps({"time": 0, "type": "viseme", "value": "p", "x": list(range(300))})
    (tmp_path / "a.marks").write_text(line + "\n")
    with pytest.raises(ConfigError, match=r"a.marks:1: more than 256 JSON numbers on one line"):
        load_transcript(tmp_path / "a.marks", FORMATS)


def test_a_profile_larger_than_max_profile_bytes_is_refused_before_yaml_reads_it(tmp_path):
    from mimika.pipeline.profile import read_profile_file

    path = tmp_path / "big.yaml"
    path.write_text("renderer:\n" + "".join(f"  k{i}: {i}\n" for i in range(30000)))  # ~390 KB
    with pytest.raises(ConfigError, match=r"big.yaml: more than 262,144 bytes.*MIMIKA_MAX_PROFILE_BYTES"):
        read_profile_file(path)


@pytest.mark.parametrize("name", ["a: b.tsv", "#x.tsv", "null"])
def test_a_transcript_path_is_a_path_whatever_yaml_would_make_of_it(tmp_path, mimika, name):
    (tmp_path / name).write_text("0.00\tX\n0.09\tC\n0.50\tX\n")
    result = mimika(
        "render", "--transcript", name, "--format", "rhubarb-tsv", "--profile", "tone", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    assert "0.50 s of speech" in result.stderr


class _BrokenFormat:
    """A plugin's reader with a bug: its own exception must still reach the user as one line."""

    name = "broken"
    extensions = (".broken",)
    can_write = False

    def read(self, path: Path):
        return int(Path(path).read_text())  # ValueError on anything but a number


def test_a_plugin_readers_own_exception_becomes_one_line(tmp_path):
    path = tmp_path / "a.broken"
    path.write_text("not a number")
    with pytest.raises(ConfigError, match=r"a.broken: cannot read as broken \(ValueError: invalid literal"):
        load_transcript(path, {"broken": _BrokenFormat()})


@pytest.mark.parametrize(
    "value, message", [("1e999", "a finite number"), ("1e-300", "greater than or equal to 1")]
)
def test_the_live_sections_fps_is_finite_and_sane(value, message):
    from mimika.pipeline.live import LiveConfig
    from mimika.pipeline.profile import validate_section

    with pytest.raises(ConfigError, match=rf"live.fps: input should be {message}"):
        validate_section(LiveConfig, {"fps": float(value)}, "x.yaml: live")


# --- outputs that cannot be written, inputs that are not files --------------------------------


def run_bounded(*args: str, cwd: Path, file_bytes: int | None = None) -> subprocess.CompletedProcess:
    """As run_mimika, with a short timeout (a command that waits for ever fails, not hangs) and,
    given `file_bytes`, the file-size limit a full disk would set (writes past it fail: EFBIG)."""

    def limit_files() -> None:
        if file_bytes is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_bytes, file_bytes))

    return subprocess.run(
        [sys.executable, "-m", "mimika.pipeline", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=25,  # below pytest-timeout's 30 s, so a hang reads as one
        preexec_fn=limit_files,
    )


def one_error(result: subprocess.CompletedProcess, message: str) -> None:
    assert result.returncode == 2, result.stderr
    assert result.stderr == f"mimika: error: {message}\n", result.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["export", "--transcript", "ok.tsv", "-o", "/proc/self/x.jsonl"],
         "-o /proc/self/x.jsonl: folder /proc/self is not writable"),
        (["export", "--transcript", "ok.tsv", "-o", "fifo.csv"], "-o fifo.csv: is a FIFO, not a regular file"),
        (["render", "--transcript", "ok.tsv", "--profile", "tone", "--export", "/proc/self/x.jsonl"],
         "--export /proc/self/x.jsonl: folder /proc/self is not writable"),
        (["render", "--transcript", "ok.tsv", "--profile", "tone", "--export", "nowhere/x.csv"],
         "--export nowhere/x.csv: folder nowhere does not exist"),
    ],
)  # fmt: skip
def test_an_export_that_cannot_be_written_is_refused_before_the_work(tmp_path, mimika, args, message):
    (tmp_path / "ok.tsv").write_text("0.00\tX\n0.09\tC\n1.0\tX\n")
    os.mkfifo(tmp_path / "fifo.csv")  # renamed over, it would be lost; opened, it would wait
    one_error(mimika(*args, cwd=tmp_path), message)  # one line: no progress bar, no render
    assert stat.S_ISFIFO(os.stat(tmp_path / "fifo.csv").st_mode)


def test_a_failed_export_write_is_one_line_and_leaves_nothing(tmp_path):
    (tmp_path / "ok.tsv").write_text("0.00\tX\n0.09\tC\n1.0\tX\n")
    result = run_bounded("export", "--transcript", "ok.tsv", "-o", "x.csv", cwd=tmp_path, file_bytes=2048)
    one_error(result, "x.csv: cannot write (File too large)")  # the CSV is ~5 KB
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.tsv"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["render", "--text-file", "fifo", "--profile", "tone"], "--text-file: fifo is a FIFO, not a regular file"),
        (["render", "--transcript", "fifo", "--profile", "tone"], "--transcript: fifo is a FIFO, not a regular file"),
        (["render", "--transcript", "ok.tsv", "--audio", "fifo", "--profile", "tone"],
         "--audio: fifo is a FIFO, not a regular file"),
        (["export", "--transcript", "ok.tsv", "--audio", "fifo", "-o", "x.csv"],
         "--audio: fifo is a FIFO, not a regular file"),
        (["render", "hi", "--profile", "tone", "--set", "synthesizer.use=replay", "--set", "synthesizer.transcript=ok.tsv",
          "--set", "synthesizer.audio=fifo"], "fifo: is a FIFO, not a WAV file"),
    ],
)  # fmt: skip
def test_a_fifo_with_no_writer_is_refused_not_waited_on(tmp_path, args, message):
    (tmp_path / "ok.tsv").write_text("0.00\tX\n0.09\tC\n1.0\tX\n")
    os.mkfifo(tmp_path / "fifo")
    result = run_bounded(*args, cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.endswith(f"{message}\n"), result.stderr
    assert result.stderr.count("\n") == 1


def test_the_readers_refuse_a_fifo_before_opening_it(tmp_path):
    """What a profile's path or a batch item reaches: the readers themselves, not only the CLI."""
    os.mkfifo(tmp_path / "t.jsonl")
    os.mkfifo(tmp_path / "a.wav")
    with pytest.raises(ConfigError, match=r"t.jsonl: cannot read: a FIFO, not a regular file"):
        read_transcript(tmp_path / "t.jsonl")
    with pytest.raises(ConfigError, match=r"a.wav: is a FIFO, not a WAV file"):
        wav_info(tmp_path / "a.wav")


@pytest.mark.parametrize(
    "args, message",
    [
        (["render", "--transcript", "/dev/zero", "--profile", "tone"],
         "--transcript: /dev/zero is a character device, not a regular file"),
        (["render", "--transcript", "random.tsv", "--profile", "tone"],
         "--transcript: random.tsv is a character device, not a regular file"),
        (["export", "--transcript", "/dev/zero", "-o", "x.csv"],
         "--transcript: /dev/zero is a character device, not a regular file"),
        (["export", "--transcript", "folder", "-o", "x.csv"], "--transcript: folder is a directory, not a regular file"),
        (["check", "folder/"], "folder/: is a directory, not a profile file"),
        (["check", "./fifo.yaml"], "./fifo.yaml: is a FIFO, not a profile file"),
    ],
)  # fmt: skip
def test_an_input_that_is_not_a_file_says_what_it_is(tmp_path, args, message):
    (tmp_path / "random.tsv").symlink_to("/dev/urandom")
    (tmp_path / "folder").mkdir()
    os.mkfifo(tmp_path / "fifo.yaml")
    one_error(run_bounded(*args, cwd=tmp_path), message)
