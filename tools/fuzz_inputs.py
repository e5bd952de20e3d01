"""The inputs tools/fuzz.py throws at the readers: hypothesis strategies, structured but hostile.

Each strategy gives the bytes (or text) one reader takes. Most start from a real example of
the format (tests/data/interop, the profiles, a recorded transcript) and mutate it where it
hurts: numbers made huge, NaN, negative or not numbers; strings with NUL, lone surrogates,
paths or a megabyte of text; values of the wrong type; nesting thousands deep; lines
repeated thousands of times; the file cut anywhere. Raw bytes come in as well.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
INTEROP = ROOT / "tests" / "data" / "interop"

# --- hostile atoms ------------------------------------------------------------------------------

HOSTILE_NUMBERS: list[Any] = [
    0, -1, -0.0, 1, 0.5, 1e6, 1e14, 100000, 99999999999, 2**31, 2**63, 2**64 + 1, -(2**63),
    1e308, float("inf"), float("-inf"), float("nan"), 1e-300, 5e-324, 10**30,
]  # fmt: skip
HOSTILE_NUMBER_TEXT = [
    "1e999", "-1e999", "nan", "NaN", "inf", "-inf", "Infinity", "-1", "-0", "0", "1e14", "1e6",
    "99999999999", "100000.0", "1e-300", "0x10", "1_000", "\u0661\u0662", "\uff11", "1e", ".", "-",
    "+5", "9" * 5000, "1." + "0" * 400, "",
]  # fmt: skip
HOSTILE_STRINGS = [
    "", " ", "\x00", "a\x00b", "\ud800", "x\udfffy", "\ufeff", "\u202e", "\r\n", "\t", "\\", '"',
    "../../../../etc/passwd", "/dev/zero", "/dev/stdin", "C:\\x\\y.wav", "%s%n%x", "{}", "[]",
    "joy", "neutral", "X", "sil", "\u00e9", "\U0001f600", "a" * 70000,
]  # fmt: skip
HOSTILE_BYTES = [
    b"\x00", b"\xed\xa0\x80", b"\xff\xfe", b"\xfe\xff", b"\xef\xbb\xbf", b"\xff", b"\xc3", b"\r",
    b"\n" * 3, b"[" * 3000, b"{" * 3000, b"<a>" * 3000, b"\x1a", b"\\u0000", b"\\ud800",
]  # fmt: skip

big_text = st.integers(1, 20).map(lambda k: "ab [joy] " * (k * 13000))
numbers = st.one_of(
    st.sampled_from(HOSTILE_NUMBERS),
    st.integers(),
    st.floats(allow_nan=True, allow_infinity=True),
)
any_text = st.text(st.characters(exclude_categories=()), max_size=40)
strings = st.one_of(st.sampled_from(HOSTILE_STRINGS), any_text)
scalars = st.one_of(numbers, strings, st.booleans(), st.none())
json_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.one_of(strings, st.sampled_from(["type"])), inner, max_size=4),
    ),
    max_leaves=12,
)


def nested(depth: int, leaf: Any = 0) -> Any:
    """A value `depth` lists deep, built without recursion (json.dumps copes to ~1e4)."""
    value: Any = leaf
    for index in range(depth):
        value = [value] if index % 2 else {"a": value}
    return value


deep_values = st.integers(50, 900).map(nested)  # deeper ones are written as text (json.dumps recurses)
hostile_values = st.one_of(scalars, scalars, scalars, json_values, json_values, deep_values, big_text)

# --- serialising ----------------------------------------------------------------------------------


def to_json(value: Any, ascii_only: bool) -> bytes:
    """JSON with NaN/Infinity as Python writes them; lone surrogates escaped, or raw (bad UTF-8)."""
    try:
        text = json.dumps(value, allow_nan=True, ensure_ascii=ascii_only)
    except (RecursionError, ValueError):
        text = json.dumps(str(value)[:1000])
    return text.encode("utf-8", "surrogatepass")


def encode_text(text: str) -> bytes:
    return text.encode("utf-8", "surrogatepass")


# --- mutating a real example ---------------------------------------------------------------------

NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
WORD = re.compile(rb"[A-Za-z_~@][A-Za-z_~@0-9]*")


@st.composite
def mutated_bytes(draw: st.DrawFn, seed: bytes) -> bytes:
    """`seed` with one to four token-level mutations, then maybe cut short."""
    data = seed
    for _ in range(draw(st.integers(1, 4))):
        data = draw(_one_mutation(data))
    if draw(st.integers(0, 4)) == 0 and data:
        data = data[: draw(st.integers(0, len(data) - 1))]
    return data


def _one_mutation(data: bytes) -> st.SearchStrategy[bytes]:
    numbers_at = [m.span() for m in NUMBER.finditer(data)]
    words_at = [m.span() for m in WORD.finditer(data)]
    lines = data.split(b"\n")
    options = [
        st.tuples(st.integers(0, len(data)), st.sampled_from(HOSTILE_BYTES)).map(
            lambda t: data[: t[0]] + t[1] + data[t[0] :]
        ),
        st.tuples(st.integers(0, max(0, len(lines) - 1)), st.sampled_from([2, 10, 1000, 30000])).map(
            lambda t: b"\n".join(lines[: t[0]] + [lines[t[0]]] * t[1] + lines[t[0] + 1 :]) if lines else data
        ),
        st.integers(0, max(0, len(lines) - 1)).map(lambda i: b"\n".join(lines[:i] + lines[i + 1 :])),
    ]
    if numbers_at:
        options.append(
            st.tuples(st.sampled_from(numbers_at), st.sampled_from(HOSTILE_NUMBER_TEXT)).map(
                lambda t: data[: t[0][0]] + encode_text(t[1]) + data[t[0][1] :]
            )
        )
    if words_at:
        options.append(
            st.tuples(st.sampled_from(words_at), strings).map(
                lambda t: data[: t[0][0]] + encode_text(t[1]) + data[t[0][1] :]
            )
        )
    return st.one_of(options)


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every place in a parsed JSON value, as a key/index path."""
    found = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            found += _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            found += _paths(item, (*prefix, index))
    return found


def _replaced(value: Any, path: tuple, new: Any) -> Any:
    if not path:
        return new
    head, rest = path[0], path[1:]
    if isinstance(value, dict):
        return {**value, head: _replaced(value[head], rest, new)}
    copy = list(value)
    copy[head] = _replaced(copy[head], rest, new)
    return copy


def _dropped(value: Any, path: tuple) -> Any:
    if not path:
        return value
    if len(path) == 1:
        if isinstance(value, dict):
            return {k: v for k, v in value.items() if k != path[0]}
        return [v for i, v in enumerate(value) if i != path[0]]
    return _replaced(value, path[:1], _dropped(value[path[0]], path[1:]))


@st.composite
def mutated_json(draw: st.DrawFn, seed: Any) -> Any:
    """`seed` (parsed JSON) with one to three values replaced by hostile ones, dropped, or a key
    added, or a list made very long."""
    value = seed
    count = draw(st.integers(1, 3))
    for step in range(count):
        path = draw(st.sampled_from(_paths(value)))
        action = draw(st.sampled_from(["replace", "replace", "replace", "drop", "add", "repeat"]))
        if action == "repeat" and step < count - 1:  # a long list last: walking it again is slow
            action = "replace"
        if action == "replace":
            value = _replaced(value, path, draw(hostile_values))
        elif action == "drop":
            value = _dropped(value, path)
        elif action == "add":
            target = value
            for key in path:
                target = target[key]
            if isinstance(target, dict):
                value = _replaced(value, path, {**target, draw(strings): draw(hostile_values)})
        else:
            target = value
            for key in path:
                target = target[key]
            if isinstance(target, list) and target:
                value = _replaced(value, path, target * draw(st.sampled_from([100, 3000, 20000])))
    return value


def json_document(seed: Any) -> st.SearchStrategy[bytes]:
    return st.tuples(mutated_json(seed), st.booleans()).map(lambda t: to_json(*t))


def json_lines(seed_lines: list[Any]) -> st.SearchStrategy[bytes]:
    """JSON Lines: the whole list mutated as one value, written one element a line."""

    def write(pair: tuple[Any, bool]) -> bytes:
        items, ascii_only = pair
        items = items if isinstance(items, list) else [items]
        return b"\n".join(to_json(item, ascii_only) for item in items) + b"\n"

    return st.tuples(mutated_json(seed_lines), st.booleans()).map(write)


def read_json_lines(path: Path) -> list[Any]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


# --- the formats ----------------------------------------------------------------------------------


def mimika_seed() -> list[Any]:
    """A recorded transcript as `mimika record` writes it (header, then one event a line)."""
    from mimika.pipeline.channels import VISEMES
    from mimika.pipeline.events import Emotion, Mark, Phoneme, Sentence, Viseme, Word
    from mimika.pipeline.transcript import event_to_json

    events = [
        Sentence(0.0, 1.1),
        Word(0.05, 0.4, "Hello", 0, 5),
        Phoneme(0.05, 0.12, "h"),
        Emotion(0.4, "joy", 0.6),
        Viseme(0.5, 0.6, VISEMES[1]),
        Mark(0.7, "end"),
    ]
    header = {"format": "mimika-transcript", "version": 1, "sample_rate": 22050, "text": "Hello [joy] world",
              "alphabet": "espeak", "timing": "exact", "audio": "take.wav", "duration": 1.12}  # fmt: skip
    return [header, *(event_to_json(e) for e in events)]


SHORT_TEXTGRID = (
    b'File type = "ooTextFile"\nObject class = "TextGrid"\n\n0\n1.05\n<exists>\n1\n"IntervalTier"\n'
    b'"words"\n0\n1.05\n2\n0\n0.5\n"hello"\n0.5\n1.05\n"world"\n'
)
SEED_FILES = {
    "azure-visemes": ["hello.azure.json"],
    "polly": ["mary.marks", "mary_ssml.marks"],
    "rhubarb-json": ["hello.json"],
    "rhubarb-tsv": ["hello.tsv"],
    "rhubarb-xml": ["hello.xml"],
    "textgrid": ["hello_mfa.TextGrid"],
    "mbrola": ["bonjour.pho"],
}


def transcript_inputs(name: str) -> st.SearchStrategy[bytes]:
    """The bytes of one file for the transcript format `name`."""
    seeds: list[bytes] = [
        (INTEROP / f).read_bytes() for f in SEED_FILES.get(name, []) if (INTEROP / f).is_file()
    ]
    if name == "textgrid":
        seeds.append(SHORT_TEXTGRID)
    if name == "mimika":
        seeds.append(b"\n".join(encode_text(json.dumps(item)) for item in mimika_seed()) + b"\n")
    options: list[st.SearchStrategy[bytes]] = [st.binary(max_size=2048)]
    options += [mutated_bytes(seed) for seed in seeds]
    options += [_structured(name, seed) for seed in seeds]
    return st.one_of([o for o in options if o is not None])


def _structured(name: str, seed: bytes) -> st.SearchStrategy[bytes] | None:
    """Tree mutations for the JSON formats; None for the text ones (token mutations cover them)."""
    text = seed.decode("utf-8", "replace")
    if name in ("azure-visemes", "rhubarb-json"):
        return json_document(json.loads(text))
    if name in ("polly", "mimika"):
        return json_lines([json.loads(line) for line in text.splitlines() if line.strip()])
    return None


# --- WAV -----------------------------------------------------------------------------------------

GUID_TAIL = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
u16 = st.one_of(st.sampled_from([0, 1, 2, 3, 8, 16, 24, 32, 64, 65, 0xFFFE, 0xFFFF]), st.integers(0, 0xFFFF))
u32 = st.one_of(
    st.sampled_from([0, 1, 1000, 8000, 22050, 44100, 384000, 384001, 2**31, 2**32 - 1]),
    st.integers(0, 2**32 - 1),
)


@st.composite
def wav_inputs(draw: st.DrawFn) -> bytes:
    """A RIFF/WAVE file: a consistent header most of the time (so the samples get read), else
    hostile fields: format tags, rates, widths, sizes, chunk order."""
    consistent = draw(st.booleans())
    tag = draw(st.sampled_from([1, 3, 0xFFFE] if consistent else [1, 3, 0xFFFE, 0, 2, 0x55, 0xFFFF]))
    channels = draw(st.sampled_from([1, 2, 8]) if consistent else st.one_of(st.sampled_from([1, 2]), u16))
    rate = draw(st.sampled_from([8000, 16000, 22050, 48000]) if consistent else u32)
    widths = {1: [8, 16, 24, 32], 3: [32, 64], 0xFFFE: [8, 16, 24, 32]}
    bits = draw(
        st.sampled_from(widths[tag]) if consistent else st.one_of(st.sampled_from([8, 16, 24, 32, 64]), u16)
    )
    true_block = max(1, channels * ((bits + 7) // 8)) & 0xFFFF
    block = true_block if consistent else draw(st.one_of(st.just(true_block), u16))
    byte_rate = (rate * block) & 0xFFFFFFFF
    byte_rate = byte_rate if consistent else draw(st.one_of(st.just(byte_rate), u32))
    fmt = struct.pack("<HHIIHH", tag, channels, rate, byte_rate, block, bits)
    if tag == 0xFFFE:
        sub = draw(st.sampled_from([1, 3] if consistent else [1, 3, 2, 0xFFFF]))
        tail = (
            GUID_TAIL
            if consistent
            else draw(st.one_of(st.just(GUID_TAIL), st.binary(min_size=14, max_size=14)))
        )
        fmt += struct.pack("<HHI", 22, bits, 4) + struct.pack("<H", sub) + tail
    frames = draw(st.one_of(st.integers(0, 64), st.sampled_from([1000, 100000])))
    size = min(true_block * frames, 4096)  # hypothesis draws at most a few kB; longer bodies repeat
    long = min(true_block * frames, 4 * 1024 * 1024) // 2  # a wide or many-channel header: at most 4 MB
    body = draw(st.one_of(st.binary(min_size=size, max_size=size), st.just(b"\xff\x7f" * long)))
    if not consistent and draw(st.booleans()):
        body = body[: draw(st.integers(0, len(body)))]
    data_size = len(body) if consistent else draw(st.one_of(st.just(len(body)), u32))
    chunks = [(b"fmt ", fmt, len(fmt)), (b"data", body, data_size)]
    extra = draw(st.sampled_from(["none", "list", "odd"] if consistent else
                                 ["none", "list", "odd", "huge", "dup_fmt", "no_fmt", "data_first"]))  # fmt: skip
    if extra == "list":
        chunks.insert(1, (b"LIST", b"INFOxxxx", 8))
    elif extra == "odd":
        chunks.insert(1, (b"junk", b"abc\x00", 3))  # an odd size is padded to even
    elif extra == "huge":
        chunks.insert(1, (b"junk", b"", 2**32 - 1))
    elif extra == "dup_fmt":
        chunks.insert(0, (b"fmt ", fmt[:8], 8))
    elif extra == "no_fmt":
        chunks.pop(0)
    elif extra == "data_first":
        chunks.reverse()
    payload = b"WAVE" + b"".join(tag_ + struct.pack("<I", size) + data for tag_, data, size in chunks)
    riff = len(payload) if consistent else draw(st.one_of(st.just(len(payload)), u32))
    wav = b"RIFF" + struct.pack("<I", riff) + payload
    if not consistent and draw(st.integers(0, 5)) == 0:
        wav = wav[: draw(st.integers(0, len(wav)))]
    return wav


# --- marked text ---------------------------------------------------------------------------------

MARKUP = [
    "[joy]", "[joy 60%]", "[neutral]", "[jy]", "[joy 1e999%]", "[joy -5%]", "[joy nan%]", "[joy 100000%]",
    "[", "]", "\\[", "\\", "[[joy]]", "[joy 60", "[ joy ]", "<speak>", "</speak>", '<break time="300ms"/>',
    '<break time="1e999s"/>', '<break time="-1s"/>', '<break time="10s"/>', '<break time="nan ms"/>',
    "<break/>", '<mark name="x"/>', '<mark name=""/>', "<emphasis>", "</emphasis>",
    '<prosody rate="slow" pitch="+10%">', '<prosody rate="1e999">', '<prosody pitch="-1000%">', "</prosody>",
    "<unknown>", "<", ">", "&amp;", "&#0;", "&#xD800;", "&bogus;", "<!--", "-->", "<![CDATA[", "<?xml?>",
]  # fmt: skip


@st.composite
def marked_texts(draw: st.DrawFn) -> str:
    """Words, markers and SSML tags in any order, with hostile characters and deep nesting."""
    kind = draw(st.sampled_from(["tokens", "tokens", "tokens", "deep", "any", "big"]))
    if kind == "any":
        return draw(st.text(st.characters(exclude_categories=()), max_size=200))
    if kind == "big":
        return draw(big_text)
    if kind == "deep":
        depth = draw(st.integers(10, 20000))
        tag = draw(st.sampled_from(["<emphasis>", '<prosody rate="fast">', "[", "<speak>"]))
        return ("<speak>" if tag.startswith("<") and tag != "<speak>" else "") + tag * depth + " hi"
    pieces = draw(st.lists(st.one_of(st.sampled_from(MARKUP), strings, st.just(" hello ")), max_size=30))
    text = "".join(pieces)
    return draw(st.sampled_from([text, f"<speak>{text}</speak>"]))


# --- profiles ------------------------------------------------------------------------------------

SECTIONS = [
    "synthesizer",
    "mapper",
    "animator",
    "renderer",
    "audio",
    "live",
    "responder",
    "extends",
    "description",
]
KEYS = [
    "use", "voice", "rate", "path", "size", "fps", "tessellation", "model", "coarticulation", "preset", "crf",
    "queue", "latency", "transcript", "audio", "chunk_ms", "camera", "distance", "compensation", "horizon",
    "history", "buffer_ahead", "fade", "ease", "frame_log", "command", "timeout", "cwd", "pitch", "x",
]  # fmt: skip
YAML_TEXT = [
    "1e999", ".nan", ".inf", "-.inf", "[" * 3000, "{" * 3000, "!!python/object/apply:os.system ['true']",
    "!!binary AAAA", "*undefined", "&a [*a]", "'", '"\\ud800"', '"\\0"', "~", "null", "0x7fffffff",
    "99999999999999999999999999", "[640, 640]", "[1e999, 2]", "[-2, 0]", "{a: 1}", "yes", "", "\t", "\x00",
]  # fmt: skip
BILLION_LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8)
)


@st.composite
def profile_inputs(draw: st.DrawFn) -> tuple[bytes, list[str]]:
    """A YAML profile and --set overrides, both hostile."""
    kind = draw(st.sampled_from(["tree", "tree", "tree", "seed", "text", "laughs", "deep", "bytes"]))
    if kind == "tree":
        data = {
            draw(st.one_of(st.sampled_from(SECTIONS), strings)): draw(
                st.one_of(st.dictionaries(st.sampled_from(KEYS), hostile_values, max_size=4), hostile_values)
            )
            for _ in range(draw(st.integers(0, 5)))
        }
        if draw(st.booleans()):
            data.setdefault(
                "extends", draw(st.sampled_from(["default", "tone", "nope", "../x.yaml", "/dev/zero"]))
            )
        document = _yaml(data)
    elif kind == "seed":
        seeds = sorted((ROOT / "profiles").glob("*.yaml"))
        document = draw(mutated_bytes((draw(st.sampled_from(seeds))).read_bytes()))
    elif kind == "text":
        lines = [
            f"{draw(st.sampled_from(SECTIONS))}: {{{draw(st.sampled_from(KEYS))}: {draw(st.sampled_from(YAML_TEXT))}}}"
        ]
        document = encode_text("\n".join(lines) + "\n")
    elif kind == "laughs":
        document = encode_text(BILLION_LAUGHS + "renderer: {size: *i}\n")
    elif kind == "deep":
        depth = draw(st.integers(50, 20000))
        document = encode_text("renderer: " + "[" * depth + "]" * depth + "\n")
    else:
        document = draw(st.binary(max_size=1024))
    return document, draw(st.lists(override_items(), max_size=3))


def _yaml(data: Any) -> bytes:
    try:
        return encode_text(yaml.safe_dump(data, allow_unicode=True))
    except (yaml.YAMLError, RecursionError, UnicodeError, ValueError):
        return encode_text(json.dumps(str(data)[:2000]))


@st.composite
def override_items(draw: st.DrawFn) -> str:
    section = draw(st.one_of(st.sampled_from(SECTIONS), strings))
    keys = draw(
        st.one_of(
            st.lists(st.sampled_from(KEYS), min_size=0, max_size=4),
            st.integers(50, 3000).map(lambda n: ["a"] * n),
        )
    )
    value = draw(st.one_of(st.sampled_from(YAML_TEXT), strings, numbers.map(repr)))
    separator = draw(st.sampled_from(["=", "=", "", "==", " = "]))
    return ".".join([section, *keys]) + separator + value


# --- WebSocket messages ------------------------------------------------------------------------

MESSAGE_SEEDS = [
    {"type": "say", "text": "Hello [joy] there", "ref": 1},
    {"type": "chat", "text": "How are you?", "ref": "a"},
    {"type": "emotion", "name": "joy", "intensity": 0.6},
    {"type": "cancel", "id": 3},
    {"type": "interrupt"},
    {"type": "ping", "ref": 7},
]


@st.composite
def messages(draw: st.DrawFn) -> str | bytes:
    """One WebSocket frame: a mutated message (JSON text, maybe with raw lone surrogates), or bytes."""
    kind = draw(st.sampled_from(["tree", "tree", "tree", "tree", "deep", "text", "bytes", "big"]))
    if kind == "bytes":
        return draw(st.binary(max_size=256))
    if kind == "text":
        return draw(st.text(st.characters(exclude_categories=()), max_size=200))
    if kind == "deep":
        return "[" * draw(st.integers(50, 100000))
    if kind == "big":
        return json.dumps({"type": "say", "text": draw(big_text)})
    value = draw(mutated_json(draw(st.sampled_from(MESSAGE_SEEDS))))
    try:
        return json.dumps(value, allow_nan=True, ensure_ascii=draw(st.booleans()))
    except (RecursionError, ValueError):
        return json.dumps(str(value)[:1000])
