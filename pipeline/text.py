"""Marked text: plain words plus emotion markers and a small SSML subset.

`[joy 60%]` sets an emotion from that point on; `\\[` is a literal bracket. The
SSML subset is what synthesizers commonly honour: <speak>, <mark name=.../>,
<break time=.../>, <emphasis> and <prosody rate=... pitch=...>. Parsing keeps
every marker's position in the plain text and a map back to the source, so that
word events can point at the user's own characters.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from .emotions import canonical_emotion, known_emotion_names
from .errors import ConfigError
from .limits import limit


class TextError(ValueError):
    """A mistake in marked text, with the 1-based column it was found at (None: the whole text)."""

    def __init__(self, message: str, column: int | None) -> None:
        super().__init__(f"column {column}: {message}" if column is not None else message)
        self.column = column


@dataclass(frozen=True)
class EmotionMarker:
    position: int
    name: str
    intensity: float = 1.0


@dataclass(frozen=True)
class NamedMark:
    position: int
    name: str


@dataclass(frozen=True)
class Break:
    position: int
    seconds: float


@dataclass(frozen=True)
class Span:
    """An <emphasis> or <prosody> range of the plain text, end exclusive."""

    start: int
    end: int
    tag: str
    attributes: tuple[tuple[str, str], ...] = ()


Marker = EmotionMarker | NamedMark | Break


@dataclass(frozen=True)
class SsmlText:
    ssml: str
    plain_index: tuple[int, ...] = field(repr=False)
    """For each character of `ssml`, the index in the plain text it came from, or -1."""


@dataclass(frozen=True)
class MarkedText:
    source: str
    text: str
    markers: tuple[Marker, ...] = ()
    spans: tuple[Span, ...] = ()
    source_offsets: tuple[int, ...] = field(default=(), repr=False)
    """Source index of each plain-text character, plus one entry for the end."""

    @classmethod
    def plain(cls, text: str) -> MarkedText:
        return cls(text, text, source_offsets=tuple(range(len(text) + 1)))

    @property
    def emotions(self) -> tuple[EmotionMarker, ...]:
        return tuple(m for m in self.markers if isinstance(m, EmotionMarker))

    def source_position(self, plain_index: int) -> int:
        """Where plain-text character `plain_index` stands in the source (clamped)."""
        if not self.source_offsets:
            return plain_index
        return self.source_offsets[max(0, min(plain_index, len(self.source_offsets) - 1))]

    def to_ssml(self, omit: frozenset[int] = frozenset()) -> SsmlText:
        """SSML for a synthesizer; emotion marker i becomes <mark name="emotion:i"/>.

        Markers whose index is in `omit` are left out (a synthesizer that places them
        by other means, e.g. where its engine drops marks).
        """
        opens: dict[int, list[Span]] = {}
        closes: dict[int, list[Span]] = {}
        for span in self.spans:
            opens.setdefault(span.start, []).append(span)
            closes.setdefault(span.end, []).append(span)
        at: dict[int, list[str]] = {}
        for index, marker in enumerate(self.markers):
            if index in omit:
                continue
            at.setdefault(marker.position, []).append(_marker_tag(index, marker))
        pieces: list[str] = []
        plain_index: list[int] = []

        def emit(piece: str, origin: int) -> None:
            pieces.append(piece)
            plain_index.extend([origin] * len(piece))

        emit("<speak>", -1)
        for i in range(len(self.text) + 1):
            for span in reversed(closes.get(i, [])):
                emit(f"</{span.tag}>", -1)
            for tag in at.get(i, []):
                emit(tag, -1)
            for span in sorted(opens.get(i, []), key=lambda s: -s.end):
                attrs = "".join(f' {k}="{_escape(v)}"' for k, v in span.attributes)
                emit(f"<{span.tag}{attrs}>", -1)
            if i < len(self.text):
                emit(_escape(self.text[i]), i)
        emit("</speak>", -1)
        return SsmlText("".join(pieces), tuple(plain_index))


def _marker_tag(index: int, marker: Marker) -> str:
    if isinstance(marker, Break):
        return f'<break time="{round(marker.seconds * 1000)}ms"/>'
    if isinstance(marker, EmotionMarker):
        return f'<mark name="emotion:{index}"/>'
    return f'<mark name="{_escape(marker.name)}"/>'


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


_MARKER = re.compile(r"\s*([A-Za-z_]+)\s*(?:\s(\d+(?:\.\d+)?)\s*%)?\s*")
_TAG = re.compile(r"<(/?)([A-Za-z][\w:-]*)((?:\s+[\w:-]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*)\s*(/?)>")
_ATTR = re.compile(r"([\w:-]+)\s*=\s*(?:\"([^\"]*)\"|'([^']*)')")
_ENTITIES = {"&amp;": "&", "&lt;": "<", "&gt;": ">", "&quot;": '"', "&apos;": "'"}
_SPAN_TAGS = {"emphasis": (), "prosody": ("rate", "pitch", "volume")}
_BREAK_STRENGTH = {"none": 0.0, "x-weak": 0.1, "weak": 0.2, "medium": 0.4, "strong": 0.7, "x-strong": 1.0}


_NOT_TEXT = re.compile("[\x00\ud800-\udfff]")
"""NUL (a C engine stops reading there, dropping the rest) and lone surrogates (no UTF-8
encodes them, so the engine fails late): refused before any work is done."""


def parse_marked_text(source: str) -> MarkedText:
    """Parse `source`; raise TextError naming the column of the first mistake."""
    check_text(source)
    parser = _Parser(source)
    parser.run()
    return MarkedText(
        source=source,
        text="".join(parser.text),
        markers=tuple(parser.markers),
        spans=tuple(sorted(parser.spans, key=lambda s: (s.start, -s.end))),
        source_offsets=(*parser.offsets, len(source)),
    )


def check_text(source: str) -> None:
    """The size (max_text_bytes, checked first: parsing 10 MB takes seconds) and the
    characters no synthesizer can take."""
    cap = int(limit("max_text_bytes"))
    if len(source) > cap or (len(source) * 4 > cap and len(source.encode("utf-8", "surrogatepass")) > cap):
        raise TextError(
            f"text is more than {cap:,} bytes (set MIMIKA_MAX_TEXT_BYTES to raise the limit)", None
        )
    bad = _NOT_TEXT.search(source)
    if bad is not None:
        code = ord(bad.group())
        if code == 0:
            what = "a NUL character (\\0) is not allowed in text"
        elif 0xDC80 <= code <= 0xDCFF:  # how Python decodes a command line's non-UTF-8 byte
            what = f"byte 0x{code - 0xDC00:02X} is not UTF-8 (read as the lone surrogate U+{code:04X})"
        else:
            what = f"U+{code:04X} is a lone surrogate, not a character (text that was not valid UTF-8?)"
        raise TextError(what, bad.start() + 1)


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source
        self.text: list[str] = []
        self.offsets: list[int] = []
        self.markers: list[Marker] = []
        self.spans: list[Span] = []
        self.open_tags: list[tuple[str, int, tuple[tuple[str, str], ...], int]] = []
        self.break_seconds = 0.0

    def run(self) -> None:
        src, i = self.source, 0
        while i < len(src):
            char = src[i]
            if char == "\\" and i + 1 < len(src) and src[i + 1] in "[]\\<":
                self.put(src[i + 1], i)
                i += 2
            elif char == "[":
                i = self.marker(i)
            elif char == "<" and i + 1 < len(src) and (src[i + 1].isalpha() or src[i + 1] == "/"):
                i = self.tag(i)
            elif char == "&":
                entity = next((e for e in _ENTITIES if src.startswith(e, i)), None)
                self.put(_ENTITIES[entity] if entity else "&", i)
                i += len(entity) if entity else 1
            else:
                self.put(char, i)
                i += 1
        if self.open_tags:
            tag, _, _, column = self.open_tags[-1]
            raise TextError(f"<{tag}> is never closed", column)

    def put(self, char: str, source_index: int) -> None:
        self.text.append(char)
        self.offsets.append(source_index)

    def marker(self, start: int) -> int:
        close = self.source.find("]", start)
        if close < 0:
            raise TextError("'[' opens a marker that is never closed (write \\[ for a bracket)", start + 1)
        body = self.source[start + 1 : close]
        match = _MARKER.fullmatch(body)
        if not match:
            raise TextError(f"[{body}] is not a marker: expected [emotion] or [emotion 60%]", start + 1)
        name, percent = match.group(1), match.group(2)
        emotion = canonical_emotion(name)
        if emotion is None:
            known = ", ".join(known_emotion_names())
            raise TextError(f"unknown emotion '{name}' (known: {known})", start + 2 + match.start(1))
        intensity = 1.0 if percent is None else float(percent) / 100.0
        if not 0.0 <= intensity <= 1.0:
            raise TextError(f"intensity {percent}% is outside 0-100%", start + 2 + match.start(2))
        self.markers.append(EmotionMarker(len(self.text), emotion, intensity))
        return close + 1

    def tag(self, start: int) -> int:
        match = _TAG.match(self.source, start)
        column = start + 1
        if not match:
            raise TextError("malformed tag (write \\< for a literal '<')", column)
        closing, name, raw_attrs, self_closing = match.groups()
        attrs = {
            m.group(1): m.group(2) if m.group(2) is not None else m.group(3)
            for m in _ATTR.finditer(raw_attrs)
        }
        position = len(self.text)
        if name == "speak":
            pass
        elif closing:
            if not self.open_tags or self.open_tags[-1][0] != name:
                raise TextError(f"</{name}> closes nothing that is open", column)
            tag, begin, attributes, _ = self.open_tags.pop()
            self.spans.append(Span(begin, position, tag, attributes))
        elif name == "mark":
            if "name" not in attrs:
                raise TextError("<mark> needs a name attribute", column)
            if attrs["name"].startswith("emotion:"):
                raise TextError(
                    "mark names starting with 'emotion:' are reserved for [emotion] markers", column
                )
            self.markers.append(NamedMark(position, attrs["name"]))
        elif name == "break":
            seconds = _break_seconds(attrs, column)
            self.break_seconds += seconds
            cap = limit("max_media_seconds")
            if self.break_seconds > cap:
                raise TextError(f"the breaks add up to more than {cap:g} s (the media limit)", column)
            self.markers.append(Break(position, seconds))
        elif name in _SPAN_TAGS:
            unknown = set(attrs) - set(_SPAN_TAGS[name]) - {"level"}
            if unknown:
                raise TextError(f"<{name}> has no attribute '{sorted(unknown)[0]}'", column)
            if not self_closing:
                self.open_tags.append((name, position, tuple(sorted(attrs.items())), column))
        else:
            known = "speak, mark, break, emphasis, prosody"
            raise TextError(f"unsupported tag <{name}> (supported: {known})", column)
        return match.end()


def _break_seconds(attrs: dict[str, str], column: int) -> float:
    if "time" in attrs:
        match = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*(ms|s)\s*", attrs["time"])
        if not match:
            raise TextError(f"break time '{attrs['time']}' must look like 500ms or 1.5s", column)
        value = float(match.group(1))
        return value / 1000.0 if match.group(2) == "ms" else value
    strength = attrs.get("strength", "medium")
    if strength not in _BREAK_STRENGTH:
        raise TextError(f"break strength '{strength}' is not one of {', '.join(_BREAK_STRENGTH)}", column)
    return _BREAK_STRENGTH[strength]


def speakable_text(text: MarkedText | str, max_chars: int) -> MarkedText:
    """Marked text a synthesizer can speak, or a one-line ConfigError for empty, marker-only or
    oversized text: every synthesizer checks its input so."""
    if isinstance(text, str):
        if len(text) > max_chars:
            raise ConfigError(f"text is {len(text):,} characters; synthesizer.max_chars is {max_chars:,}")
        try:
            text = parse_marked_text(text)
        except TextError as exc:
            raise ConfigError(f"marked text, {exc}") from None
    if len(text.text) > max_chars:
        raise ConfigError(
            f"text is {len(text.text):,} characters; synthesizer.max_chars is {max_chars:,} "
            "(raise it in the profile, or split the text)"
        )
    if not text.text.strip():
        if text.markers:
            raise ConfigError("nothing to say: the text holds only markers, no words")
        raise ConfigError("nothing to say: the text is empty")
    return text
