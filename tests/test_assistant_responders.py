"""Responders (echo, command, rules), the sentence splitter, and the message protocol."""

from __future__ import annotations

import sys
import textwrap
import time

import pytest

from mimika.pipeline.errors import ConfigError, StageError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.text import parse_marked_text
from mimika.plugins.assistant.protocol import (
    Cancel,
    Interrupt,
    Limits,
    Ping,
    ProtocolError,
    Say,
    SetEmotion,
    parse_message,
)
from mimika.plugins.assistant.responders import SentenceSplitter, build_responder, parse_options, sentences_of
from mimika.plugins.assistant.rules import DEMO_RULES, load_rules


@pytest.fixture(scope="module")
def registry():
    return load_registry()


def test_responders_are_registered_through_the_hook(registry):
    assert {"echo", "command", "rules"} <= set(registry.names("responder"))
    assert registry.get("responder", "rules").plugin == "assistant"


def test_unknown_responder_and_option_are_one_line_errors(registry):
    with pytest.raises(ConfigError, match=r"unknown responder 'rulez' \(did you mean 'rules'\?\)"):
        build_responder(registry, "rulez")
    with pytest.raises(ConfigError, match=r"responder rules\.pth: unknown key \(did you mean 'path'\?\)"):
        build_responder(registry, "rules", {"pth": "x.yaml"})
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_options(["timeout"])
    assert parse_options(["timeout=5", "command=cat -n"]) == {"timeout": 5, "command": "cat -n"}


# --- sentence splitting --------------------------------------------------------


def test_splitter_hands_out_sentences_as_soon_as_they_are_complete():
    splitter = SentenceSplitter()
    assert splitter.feed("Hello there") == []
    assert splitter.feed("! How are") == ["Hello there!"]
    assert splitter.feed(" you? I am") == ["How are you?"]
    assert splitter.flush() == ["I am"]
    assert splitter.flush() == []


def test_splitter_keeps_markers_numbers_and_abbreviations_whole():
    pieces = ["[joy 60%] Pi is 3.", "14, said Dr. Smith. [surprise] Really?! ", "Yes", "\nNext line"]
    assert list(sentences_of(pieces)) == [
        "[joy 60%] Pi is 3.14, said Dr. Smith.",
        "[surprise] Really?!",
        "Yes",
        "Next line",
    ]
    # a sentence end inside a marker or an SSML tag is not an end
    tagged = ['Wait <break time="1.5s"/> here. Go']
    assert list(sentences_of(tagged)) == ['Wait <break time="1.5s"/> here.', "Go"]
    assert list(sentences_of(["An escaped \\[bracket. Done"])) == ["An escaped \\[bracket.", "Done"]
    # every sentence is still valid marked text
    for sentence in sentences_of(["[joy] One. [sadness 20%] Two! Three"]):
        parse_marked_text(sentence)


def test_splitter_byte_by_byte_equals_whole():
    text = "[joy 60%] Hello! Nice to see you. The value is 2.5 today... Right? Yes.\nBye"
    whole = list(sentences_of([text]))
    assert list(sentences_of(list(text))) == whole
    assert len(whole) == 6


# --- echo and rules --------------------------------------------------------------


def test_echo_says_the_line_back(registry):
    assert list(build_responder(registry, "echo").respond("hi there")) == ["hi there"]


def test_demo_rules_answer_with_emotions(registry):
    rules = build_responder(registry, "rules")
    first = "".join(rules.respond("Hello, Mimika!"))
    second = "".join(rules.respond("hey"))
    assert first.startswith("[joy 60%] Hello!") and second != first  # round-robin replies
    assert "Pleased to meet you, Ada." in "".join(rules.respond("my name is Ada"))
    joke = parse_marked_text("".join(rules.respond("tell me a joke")))
    assert {m.name for m in joke.emotions} >= {"joy", "surprise"}
    assert "did not understand" in "".join(rules.respond("qwertyuiop"))


def test_rules_groups_cannot_inject_markers(tmp_path, registry):
    path = tmp_path / "r.yaml"
    path.write_text('rules:\n  - {match: "say (?P<what>.+)", reply: "You said {what}."}\n')
    responder = build_responder(registry, "rules", {"path": str(path)})
    reply = "".join(responder.respond("say [anger] <mark name='x'/>"))
    marked = parse_marked_text(reply)
    assert marked.markers == () and "[anger]" in marked.text


@pytest.mark.parametrize(
    "body, message",
    [
        ("rules: [", r"r\.yaml:\d+: invalid YAML"),
        ("- a", "a rules file is a mapping"),
        ("rulez: []", "rulez: unknown key"),
        ("rules:\n  - {match: '(', reply: hi}", r"rules\[0\]\.match: not a valid regular expression"),
        ("rules:\n  - {match: a}", r"rules\[0\]: each rule is a mapping with exactly 'match' and 'reply'"),
        ("rules:\n  - {match: a, reply: '[jy] hi'}", r"reply: '\[jy\] hi': column 2: unknown emotion"),
        ("rules:\n  - {match: a, reply: 'hi {who}'}", r"\{who\} is not a named group"),
        ("rules:\n  - {match: a, reply: []}", "must be a reply or a list of replies"),
        ("fallback: 'oops {'", r"fallback: 'oops \{': bad \{group\}"),
    ],
)
def test_bad_rules_files_are_one_line_errors(tmp_path, body, message):
    path = tmp_path / "r.yaml"
    path.write_text(body)
    with pytest.raises(ConfigError, match=message) as info:
        load_rules(path)
    assert "\n" not in str(info.value)


def test_missing_rules_file(tmp_path):
    with pytest.raises(ConfigError, match="rules file not found"):
        load_rules(tmp_path / "none.yaml")


def test_demo_rules_file_ships_in_the_package():
    rules, fallback = load_rules(DEMO_RULES)
    assert len(rules) >= 8 and fallback.replies


# --- command ----------------------------------------------------------------------


def _script(tmp_path, body: str) -> str:
    path = tmp_path / "bot.py"
    path.write_text(textwrap.dedent(body))
    return f"{sys.executable} -u {path}"


def test_command_gets_the_line_on_stdin_and_streams_stdout(tmp_path, registry):
    command = _script(
        tmp_path,
        """
        import sys, time
        line = sys.stdin.readline().strip()
        print(f"You said {line}.", flush=True)
        time.sleep(0.8)
        print("[joy] Done.", flush=True)
        """,
    )
    responder = build_responder(registry, "command", {"command": command, "timeout": 10})
    started = time.monotonic()
    arrivals = []
    for piece in responder.respond("hello world"):
        arrivals.append((time.monotonic() - started, piece))
    text = "".join(piece for _, piece in arrivals)
    assert text == "You said hello world.\n[joy] Done.\n"
    assert arrivals[0][1].startswith("You said hello world.") and "Done" not in arrivals[0][1]  # streamed
    assert arrivals[-1][0] - arrivals[0][0] > 0.3


def test_command_failure_is_one_line_with_status_and_stderr(tmp_path, registry):
    body = "import sys\nprint('partial')\nsys.stderr.write('trace\\nmodel not loaded\\n')\nsys.exit(3)\n"
    command = _script(tmp_path, body)
    responder = build_responder(registry, "command", {"command": command})
    pieces = []
    with pytest.raises(StageError, match=r"'python[\d.]*' exited with status 3: model not loaded$"):
        for piece in responder.respond("x"):
            pieces.append(piece)
    assert "".join(pieces) == "partial\n"


def test_command_timeout_stops_the_program(tmp_path, registry):
    marker = tmp_path / "still-running"
    command = _script(
        tmp_path,
        f"""
        import time, pathlib
        print("thinking", flush=True)
        time.sleep(5)
        pathlib.Path({str(marker)!r}).write_text("late")
        """,
    )
    responder = build_responder(registry, "command", {"command": command, "timeout": 0.8})
    started = time.monotonic()
    with pytest.raises(StageError, match=r"ran past its timeout of 0\.8 s; stopped it"):
        list(responder.respond("x"))
    assert time.monotonic() - started < 3
    time.sleep(0.1)
    assert not marker.exists()


def test_command_that_does_not_exist_is_a_config_error(registry):
    with pytest.raises(ConfigError, match="program 'no-such-program-xyz' not found"):
        build_responder(registry, "command", {"command": "no-such-program-xyz --flag"})
    with pytest.raises(ConfigError, match=r"responder command\.command: required key is missing"):
        build_responder(registry, "command")
    with pytest.raises(ConfigError, match="must name a program"):
        build_responder(registry, "command", {"command": "  "})


# --- protocol -----------------------------------------------------------------------


LIMITS = Limits(max_message_bytes=200, max_text_chars=100)


def test_protocol_parses_each_client_message():
    assert parse_message('{"type": "say", "text": "[joy] Hi!", "ref": 7}', LIMITS) == Say("[joy] Hi!", 7)
    assert parse_message('{"type": "interrupt"}', LIMITS) == Interrupt()
    assert parse_message('{"type": "cancel", "id": 3}', LIMITS) == Cancel(3)
    assert parse_message('{"type": "emotion", "name": "happy", "intensity": 0.5}', LIMITS) == SetEmotion(
        "joy", 0.5
    )
    assert parse_message('{"type": "ping", "ref": "a"}', LIMITS) == Ping("a")


@pytest.mark.parametrize(
    "raw, code, message",
    [
        ("{", "not_json", "not JSON"),
        ("[1]", "not_object", "not an array"),
        ('"hi"', "not_object", "not a string"),
        ("{}", "bad_type", "type: missing"),
        ('{"type": "sing"}', "bad_type", "'sing' is not a message type"),
        ('{"type": "say"}', "bad_field", "text: required"),
        ('{"type": "say", "text": 5}', "bad_field", "text: required"),
        ('{"type": "say", "text": "hi", "voice": "x"}', "bad_field", "unknown field 'voice'"),
        ('{"type": "say", "text": "[jy] hi"}', "bad_text", "unknown emotion 'jy'"),
        ('{"type": "say", "text": "[joy]"}', "bad_text", "nothing to say"),
        ('{"type": "say", "text": "' + "a" * 150 + '"}', "too_large", "150 characters; the limit is 100"),
        ('{"type": "say", "text": "' + "a" * 250 + '"}', "too_large", "bytes; the limit is 200"),
        ('{"type": "emotion", "name": "glee"}', "bad_field", "'glee' is not an emotion"),
        ('{"type": "emotion", "name": "joy", "intensity": 2}', "bad_field", "from 0 to 1"),
        ('{"type": "emotion", "name": "joy", "intensity": true}', "bad_field", "from 0 to 1"),
        ('{"type": "emotion", "name": "joy", "intensity": NaN}', "bad_field", "from 0 to 1"),
        ('{"type": "cancel", "id": "3"}', "bad_field", "id: must be"),
        ('{"type": "ping", "ref": [1]}', "bad_field", "ref: must be"),
        (b"\x00\x01", "binary", "binary frames"),
        ("[" * 100000 + "]" * 100000, "too_large", "bytes"),
    ],
)
def test_protocol_rejects_malformed_messages_with_a_code(raw, code, message):
    with pytest.raises(ProtocolError, match=message) as info:
        parse_message(raw, LIMITS)
    assert info.value.code == code


def test_protocol_deep_nesting_is_an_error_not_a_crash():
    raw = "[" * 50 + "]" * 50
    with pytest.raises(ProtocolError) as info:
        parse_message(raw, Limits())
    assert info.value.code == "not_object"
    raw = '{"type": "ping", "ref": ' + "[" * 5000 + "]" * 5000 + "}"
    with pytest.raises(ProtocolError):
        parse_message(raw, Limits(max_message_bytes=100_000))
