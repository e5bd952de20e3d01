import contextlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mimika.pipeline.text import Break, EmotionMarker, NamedMark, TextError, parse_marked_text


def test_markers_with_positions_and_intensity():
    marked = parse_marked_text("Hello! [joy 60%] Nice to see you. [neutral]")
    assert marked.text == "Hello!  Nice to see you. "
    assert marked.markers == (EmotionMarker(7, "joy", 0.6), EmotionMarker(25, "neutral", 1.0))
    assert marked.source[marked.source_position(8)] == "N"


def test_aliases_and_escaped_bracket():
    marked = parse_marked_text(r"a \[b\] [smile] [grief 5%]")
    assert marked.text == "a [b]  "
    assert [(m.name, m.intensity) for m in marked.emotions] == [("joy", 1.0), ("sadness", 0.05)]


def test_unknown_emotion_lists_known_and_points_at_column():
    with pytest.raises(TextError) as error:
        parse_marked_text("Hi [jyo] there")
    assert error.value.column == 5
    assert "unknown emotion 'jyo'" in str(error.value) and "joy" in str(error.value)


@pytest.mark.parametrize(
    "text, message",
    [("a [joy", "never closed"), ("<foo>x</foo>", "unsupported tag"), ("<emphasis>x", "never closed"),
     ("x</prosody>", "closes nothing"), ('<break time="soon"/>', "500ms"), ("[joy 150%]", "outside 0-100%")],
)  # fmt: skip
def test_mistakes_are_text_errors(text, message):
    with pytest.raises(TextError, match=message):
        parse_marked_text(text)


def test_ssml_subset_round_trips_to_ssml():
    source = '<speak>Hi <mark name="m1"/><emphasis>there</emphasis><break time="1.5s"/> '
    source += '<prosody rate="slow" pitch="+10%">you</prosody> &amp; me</speak>'
    marked = parse_marked_text(source)
    assert marked.text == "Hi there you & me"
    assert NamedMark(3, "m1") in marked.markers and Break(8, 1.5) in marked.markers
    assert [(s.tag, marked.text[s.start : s.end]) for s in marked.spans] == [
        ("emphasis", "there"),
        ("prosody", "you"),
    ]
    ssml = marked.to_ssml()
    again = parse_marked_text(ssml.ssml)
    assert again.text == marked.text and again.markers[1:] == marked.markers[1:]
    plain = [ssml.plain_index[i] for i, ch in enumerate(ssml.ssml) if ssml.plain_index[i] >= 0]
    assert plain == sorted(plain)


def test_emotion_markers_become_numbered_marks():
    ssml = parse_marked_text("a [joy] b").to_ssml().ssml
    assert '<mark name="emotion:0"/>' in ssml


@given(st.text(max_size=80))
def test_any_string_parses_or_gives_a_text_error(text):
    try:
        marked = parse_marked_text(text)
    except TextError as error:
        assert 1 <= error.column <= len(text) + 1
        return
    assert len(marked.source_offsets) == len(marked.text) + 1
    assert all(0 <= m.position <= len(marked.text) for m in marked.markers)


@given(
    st.lists(st.sampled_from(["joy", "sadness", "word", " ", "[", "]", "\\", "<", "%", "60"]), max_size=20)
)
def test_bracket_soup_never_crashes(parts):
    with contextlib.suppress(TextError):
        parse_marked_text("".join(parts))


def test_mark_names_of_emotion_markers_are_reserved():
    with pytest.raises(TextError, match="reserved"):
        parse_marked_text('a <mark name="emotion:0"/> b')
