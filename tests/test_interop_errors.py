"""Bad input: every reader says `file:line: what is wrong` through ConfigError, and
arbitrary or mangled bytes never crash or hang one."""

from __future__ import annotations

import codecs
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mimika.pipeline.errors import ConfigError
from mimika.plugins.interop import builtin_formats

DATA = Path(__file__).parent / "data" / "interop"
FORMATS = builtin_formats()

CASES = [
    # (format, file name, content, line, message pattern)
    ("rhubarb-json", "a.json", '{"mouthCues": [\n{"start": 0, "end": 0.1, "value": "Z"}]}', 2,
     r"mouth shape must be one of A-H or X, not 'Z'"),
    ("rhubarb-json", "a.json", '{"mouthCues": [\n{"start": -0.5, "end": 0.1, "value": "A"}]}', 2,
     r"start is negative"),
    ("rhubarb-json", "a.json", '{"mouthCues": [\n{"start": 0.3, "end": 0.1, "value": "A"}]}', 2,
     r"ends \(0.1 s\) before it starts"),
    ("rhubarb-json", "a.json",
     '{"mouthCues": [\n{"start": 0.3, "end": 0.4, "value": "A"},\n{"start": 0.1, "end": 0.2, "value": "B"}]}', 3,
     r"out of order"),
    ("rhubarb-json", "a.json", '{"mouthCues": [\n{"start": "soon", "end": 0.4, "value": "A"}]}', 2,
     r"start must be a number, got 'soon'"),
    ("rhubarb-json", "a.json", '{"mouthCues": [\n{"start": 0, "value": "A"}]}', 2, r"has no 'end'"),
    ("rhubarb-json", "a.json", '{"mouthCues": [\n{"start": 0, "end": 1e999, "value": "A"}]}', 2,
     r"end must be a finite number"),
    ("rhubarb-json", "a.json", '{"mouthCues": [\n  {"start": 0,, }]}', 2, r"invalid JSON"),
    ("rhubarb-json", "a.json", '{"cues": []}', 1, r"expected a 'mouthCues' list"),
    ("rhubarb-tsv", "a.tsv", "0.00\tX\n0.10\tB\n0.05\tC\n", 3, r"out of order"),
    ("rhubarb-tsv", "a.tsv", "0.00\tX\n0.10\n", 2, r"expected 'start<TAB>shape'"),
    ("rhubarb-tsv", "a.tsv", "0.00\tX\n0.10\tQ\n", 2, r"not 'Q'"),
    ("rhubarb-xml", "a.xml", "<rhubarbResult><mouthCues>\n<mouthCue start='0'>X</mouthCue>", 2,
     r"has no 'end' attribute"),
    ("rhubarb-xml", "a.xml", "<rhubarbResult>\n<mouthCues><mouthCue start='0' end='1'>X</mouthCue>", 2,
     r"invalid XML \(no element found\)"),
    ("rhubarb-xml", "a.xml", '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaa">]>\n<rhubarbResult/>', 2,
     r"DOCTYPE is not allowed"),
    ("rhubarb-xml", "a.xml", "<html>\n</html>", 1, r"expected <rhubarbResult>"),
    ("polly", "a.marks", '{"time":0,"type":"viseme","value":"p"}\n{"time":5,"type":"phone","value":"p"}', 2,
     r"unknown speech mark type 'phone' \(known: sentence, word, viseme, ssml\)"),
    ("polly", "a.marks", '{"time":0,"type":"viseme","value":"p"}\n{"time":5,"type":"viseme","value":"x"}', 2,
     r"Polly viseme must be one of p t S T f k i r s u @ a e E o O sil, not 'x'"),
    ("polly", "a.marks", '{"time":10,"type":"viseme","value":"p"}\n{"time":5,"type":"viseme","value":"t"}', 2,
     r"out of order"),
    ("polly", "a.marks", '{"time":0,"type":"word","start":4,"end":2,"value":"x"}', 1, r"'end' \(2\) is before"),
    ("polly", "a.marks", '{"time":0,"type":"ssml","value":"emotion:glee:50"}', 1,
     r"unknown emotion 'glee' in mark 'emotion:glee:50' \(known: .*joy"),
    ("polly", "a.marks", '{"time":0,"type":"ssml","value":"emotion:joy:150"}', 1, r"not between 0 and 100"),
    ("polly", "a.marks", '{"type":"viseme","value":"p"}', 1, r"has no 'time'"),
    ("azure-visemes", "a.azure.json", '[\n{"audioOffset": 0, "visemeId": 25}]', 2,
     r"Azure viseme id must be 0-21, not 25"),
    ("azure-visemes", "a.azure.json", '[\n{"audioOffset": -5, "visemeId": 2}]', 2, r"audioOffset is negative"),
    ("azure-visemes", "a.azure.json", '[\n{"audioOffset": 0, "visemeId": 2.5}]', 2, r"whole number 0-21"),
    ("azure-visemes", "a.azure.json", '[\n{"audioOffset": 0}]', 2, r"has no 'visemeId'"),
    ("azure-visemes", "a.azure.json", '{"audioOffset": 9}\n{"audioOffset": 3, "visemeId": 1}', 1,
     r"has no 'visemeId'"),
    ("textgrid", "a.TextGrid", 'File type = "ooTextFile"\nObject class = "TextGrid"\nxmin = 0\nxmax = 1\n'
     'tiers? <exists>\nsize = 1\nitem []:\n  item [1]:\n    class = "IntervalTier"\n    name = "phones\n', 10,
     r"string is not closed"),
    ("textgrid", "a.TextGrid", 'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
     '"PointyTier"\n"x"\n0\n1\n0\n', 7, r"unknown tier class 'PointyTier' \(known: IntervalTier, TextTier\)"),
    ("textgrid", "a.TextGrid", 'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
     '"IntervalTier"\n"phones"\n0\n1\n2\n0\n0.5\n"a"\n0.4\n', 15, r"file ends where an interval's xmax"),
    ("textgrid", "a.TextGrid", 'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
     '"IntervalTier"\n"phones"\n0\n1\n2\n0.5\n1\n"a"\n0\n0.5\n"b"\n', 15, r"out of order"),
    ("textgrid", "a.TextGrid", 'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
     '"IntervalTier"\n"phones"\n0\n1\n1\n-0.5\n1\n"a"\n', 12, r"negative time"),
    ("textgrid", "a.TextGrid", 'File type = "ooTextFile"\nObject class = "Sound"\n', 2, r"not 'TextGrid'"),
    ("textgrid", "a.TextGrid", 'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1e9\n', 6,
     r"the number of tiers is 1000000000, but the file ends sooner"),
    ("mbrola", "a.pho", "; test\n_ 50\na 80 50\n", 3, r"pitch points come in pairs"),
    ("mbrola", "a.pho", "a 80 150 120\n", 1, r"pitch position 150 is not between 0 and 100"),
    ("mbrola", "a.pho", "a 80\nb -3\n", 2, r"duration is negative"),
    ("mbrola", "a.pho", "a\n", 1, r"expected 'phoneme duration_ms"),
    ("mbrola", "a.pho", "a 80 50 0\n", 1, r"pitch 0 Hz is not positive"),
]  # fmt: skip


@pytest.mark.parametrize(("fmt", "filename", "content", "line", "pattern"), CASES)
def test_bad_input_names_file_and_line(tmp_path, fmt, filename, content, line, pattern):
    path = tmp_path / filename
    path.write_text(content, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        FORMATS[fmt].read(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert re.search(pattern, message), message
    assert "\n" not in message


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_not_text_is_an_error(tmp_path, fmt):
    path = tmp_path / ("x" + FORMATS[fmt].extensions[0])
    path.write_bytes(b"\x00\x01\xff\xfe\x80garbage")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}:\d+: "):
        FORMATS[fmt].read(path)


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_missing_file_is_an_error(tmp_path, fmt):
    with pytest.raises(ConfigError, match="cannot read"):
        FORMATS[fmt].read(tmp_path / "nope")


def test_long_runs_of_labels_do_not_backtrack(tmp_path):
    """A skipped run of labels before a bad character once cost exponential time."""
    path = tmp_path / "slow.TextGrid"
    path.write_text('File type = "ooTextFile"\n' + "ab = " * 20_000 + "@")
    with pytest.raises(ConfigError, match=r":2: unexpected character '@'"):
        FORMATS["textgrid"].read(path)


def test_deep_json_nesting_is_an_error_not_a_crash(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000)
    with pytest.raises(ConfigError, match=r"nested too deeply|invalid JSON"):
        FORMATS["rhubarb-json"].read(path)


SAMPLES = {
    "rhubarb-json": "hello.json",
    "rhubarb-tsv": "hello.tsv",
    "rhubarb-xml": "hello.xml",
    "polly": "mary_ssml.marks",
    "azure-visemes": "hello.azure.json",
    "textgrid": "hello_mfa.TextGrid",
    "mbrola": "bonjour.pho",
    "livelink-csv": "../arkit/take.csv",
    "mediapipe-blendshapes": "../arkit/face.blendshapes.jsonl",
}


def _read_or_config_error(fmt: str, path: Path, data: bytes) -> None:
    path.write_bytes(data)
    try:
        FORMATS[fmt].read(path)
    except ConfigError as exc:
        assert str(exc).startswith(str(path)), str(exc)


fuzz = settings(max_examples=60, deadline=5000, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("fmt", sorted(FORMATS))
@fuzz
@given(data=st.binary(max_size=400))
@example(data=codecs.BOM_UTF16_LE + b"\x00\xd8")  # a lone surrogate
@example(data=codecs.BOM_UTF16_BE + b"\x00")  # odd length
@example(data=codecs.BOM_UTF8 + b"\xc3")  # cut in the middle of a character
@example(data=b'File type = "ooTextFile"\n"TextGrid" 0 1 <exists> 1 "TextTier" "p" 0 1 1 0.5')
def test_fuzz_arbitrary_bytes(tmp_path, fmt, data):
    _read_or_config_error(fmt, tmp_path / ("fuzz" + FORMATS[fmt].extensions[0]), data)


@st.composite
def mangled(draw, sample: bytes):
    """A real sample with a few bytes replaced, inserted or cut: close enough to parse deep."""
    data = bytearray(sample)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["replace", "insert", "delete", "truncate"]))
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "replace" and data:
            data[pos] = draw(st.sampled_from(b'0123456789.-e"{}[],:<>/ \n\tXxA\xff'))
        elif op == "insert":
            data[pos:pos] = draw(
                st.sampled_from([b"-", b"1e400", b'"', b"]", b"\n", b"NaN", b"\xc3", b"9999999"])
            )
        elif op == "delete" and data:
            del data[pos : pos + draw(st.integers(1, 8))]
        else:
            del data[pos:]
    return bytes(data)


@pytest.mark.parametrize("fmt", sorted(FORMATS))
@fuzz
@given(st.data())
def test_fuzz_mangled_samples(tmp_path, fmt, data):
    sample = (DATA / SAMPLES[fmt]).read_bytes()
    _read_or_config_error(fmt, tmp_path / ("fuzz" + FORMATS[fmt].extensions[0]), data.draw(mangled(sample)))


SOUPS = {  # fragments of each format, joined at random (labels and spaces weighted up)
    "textgrid": ['File type = "ooTextFile"\n', '"TextGrid"', "xmin", " = ", " ", "\n", "item", "[1]", ":",
                 '"a"', "0.5", "-1e3", "<exists>", "!c\n", '"', "(", "@"] + ["ab", " ", "=", "x"] * 4,
    "rhubarb-json": ['{"mouthCues":[', '{"start":', "0.1", ',"end":', "2", ',"value":"X"}', "]", "}",
                     ",", " ", "\n", '"', "-e9", "[", "{"],
    "rhubarb-tsv": ["0.1", "\t", "X", "A", "\n", " ", "-", "e9", "."],
    "rhubarb-xml": ["<rhubarbResult>", "<mouthCues>", '<mouthCue start="0" end="1">', "X", "</mouthCue>",
                    "</mouthCues>", "<metadata>", "<duration>", "1.5", "</duration>", "&amp;", "<", ">", " ",
                    "\n"],
    "polly": ['{"time":', "0", "120", ',"type":', '"viseme"', '"word"', '"ssml"', '"sentence"', ',"value":',
              '"p"', '"sil"', '"emotion:joy:5"', ',"start":1,"end":3', "}", "\n", " ", '"'],
    "azure-visemes": ["[", '{"audioOffset":', "100000", ',"visemeId":', "21", "0", "}", ",", "]", "\n",
                      " ", "-"],
    "mbrola": ["_", "a", "@U", " ", "10.5", "50", "100", ";", "#", "\n", "\t", "-", "e"],
    "livelink-csv": ["Timecode,", "BlendShapeCount,", "JawOpen", "EyeBlinkLeft", ",", "00:00:01:", "59",
                     ".5", "0.25", "1", "nan", "-", "\n", ":", " "],
    "mediapipe-blendshapes": ["[", '{"timestamp_ms":', "33", ',"blendshapes":', '[{"categoryName":',
                              '"jawOpen"', '"_neutral"', ',"score":', "0.4", "}", "]", ",", "\n", " ", "["],
}  # fmt: skip


@pytest.mark.parametrize("fmt", sorted(FORMATS))
@fuzz
@given(data=st.data())
def test_fuzz_token_soup(tmp_path, fmt, data):
    """The format's own fragments in random order and long runs: deep into the parser, and
    runs that a backtracking regex would take exponential time over (the deadline catches it)."""
    text = "".join(data.draw(st.lists(st.sampled_from(SOUPS[fmt]), min_size=20, max_size=600)))
    _read_or_config_error(fmt, tmp_path / ("soup" + FORMATS[fmt].extensions[0]), text.encode("utf-8"))
