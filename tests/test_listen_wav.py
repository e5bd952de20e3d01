"""The pocketsphinx listener on WAV files (no sound server needed): utterances found by the
endpointer, partial hypotheses while speech goes on, a final transcript, the section's
mistakes as one line; and `mimika chat --listen` answering a WAV's question."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
from pathlib import Path

import budgets
import pytest
from ci import missing
from conftest import ROOT
from speech import word_errors
from virtual_mic import espeak_wav

from mimika.pipeline.audio import read_wav
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.plugins.assistant.listening import build_listener

pytestmark = budgets.MICROPHONE

SAMPLES = ROOT.parent / "shared" / "speech-samples"
PHRASES = ["hello", "how are you", "tell me a joke", "what is your name", "goodbye", "thank you"]


def need_samples() -> Path:
    if not SAMPLES.is_dir():
        missing(f"{SAMPLES} is not here")
    return SAMPLES


def hear(options: dict, timeout: float = 60.0) -> list:
    listener = build_listener(load_registry(), None, options)
    events: list = []
    done = threading.Event()

    def on_event(event) -> None:
        events.append(event)
        if event.kind == "ended":
            done.set()

    listener.start(on_event)
    try:
        assert done.wait(timeout), "the listener never reached the end of the file"
    finally:
        listener.close()
    return events


def test_hello_is_recognized_with_the_phrase_grammar(tmp_path):
    wav = espeak_wav(tmp_path / "hello.wav", "Hello.")
    events = hear(
        {"use": "pocketsphinx", "source": "wav", "path": str(wav), "realtime": False, "phrases": PHRASES}
    )
    kinds = [e.kind for e in events]
    assert kinds[0] == "speech" and kinds[-1] == "ended" and events[-1].error is None
    finals = [e for e in events if e.kind == "final"]
    assert [f.text for f in finals] == ["hello"]
    assert finals[0].start < finals[0].end


@pytest.mark.parametrize(("listener", "most_errors"), [("whisper", 0.1), ("pocketsphinx", 0.5)])
def test_human_speech_streams_partials_then_a_final(listener: str, most_errors: float):
    """Paced as spoken, a 7-second sentence gives partial hypotheses before it ends."""
    samples = need_samples()
    wav = samples / "austen-0870.wav"
    events = hear({"use": listener, "source": "wav", "path": str(wav)})
    partials = [e for e in events if e.kind == "partial"]
    finals = [e for e in events if e.kind == "final"]
    assert len(partials) >= 3, "no streaming: the words came only at the end"
    assert partials[-1].mono < finals[0].mono
    said = " ".join(f.text for f in finals)
    reference = (samples / "austen-0870.txt").read_text().split("\n")[0].strip()
    heard, expected = normalized(said).split(), normalized(reference).split()
    errors, words = word_errors(expected, heard), len(expected)
    assert errors / words <= most_errors, f"word error rate {errors / words:.2f}: {said!r}"
    seconds = len(read_wav(wav)[0]) / 16000
    assert finals[0].end - finals[0].start == pytest.approx(seconds, abs=1.0)


def normalized(text: str) -> str:
    """Lower case, punctuation gone, "Mr." spoken as "mister": as the reference texts are written."""
    text = re.sub(r"\bmr\.?(?=\s)", "mister", text.lower())
    return " ".join(re.sub(r"[^\w' ]+", " ", text).split())


def test_a_bad_section_is_one_line():
    registry = load_registry()
    with pytest.raises(ConfigError, match=r"listener\.sourse: unknown key \(did you mean 'source'\?\)"):
        build_listener(registry, None, {"sourse": "wav"})
    with pytest.raises(ConfigError, match=r"listener\.phrases\[1\]: 'zzxqj' is not in the pronunciation"):
        build_listener(registry, None, {"use": "pocketsphinx", "phrases": ["hello", "zzxqj there"]})
    with pytest.raises(ConfigError, match="unknown listener 'sphinx'"):
        build_listener(registry, None, {"use": "sphinx"})
    listener = build_listener(registry, None, {"source": "wav"})
    with pytest.raises(ConfigError, match=r"listener\.path: source wav needs a WAV file"):
        listener.start(lambda event: None)


@pytest.mark.parametrize(
    "settings",
    [["use=whisper"], ["use=pocketsphinx", "phrases=[hello, how are you, goodbye]"]],
    ids=["whisper", "pocketsphinx"],
)
def test_chat_listen_answers_a_wav_question(tmp_path, settings: list[str]):
    """`mimika chat --listen` end to end: the question heard, the rules' answer spoken."""
    wav = espeak_wav(tmp_path / "question.wav", "Hello.")
    command = [
        sys.executable, "-m", "mimika.pipeline", "chat", "-p", "assistant-headless", "-r", "rules", "--listen",
        "--listen-set", "source=wav", "--listen-set", f"path={wav}",
    ]  # fmt: skip
    for setting in settings:
        command += ["--listen-set", setting]
    done = subprocess.run(command, input="", capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert normalized(lines[0]) == "you hello"
    assert lines[1].startswith("mimika> Hello!")


def test_chat_listen_set_needs_listen():
    command = [sys.executable, "-m", "mimika.pipeline", "chat", "--listen-set", "source=wav"]
    done = subprocess.run(command, input="", capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 2 and done.stderr.strip() == "mimika: error: --listen-set needs --listen"


def test_mimika_check_reads_the_listener_section(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(
        "extends: assistant-headless\nlistener: {use: pocketsphinx, source: pulse, silence: 0.25}\n"
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text("extends: assistant-headless\nlistener: {use: pocketsphinx, silense: 0.25}\n")
    command = [sys.executable, "-m", "mimika.pipeline", "check"]
    done = subprocess.run([*command, str(good)], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    done = subprocess.run([*command, str(bad)], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "mimika: error: bad.yaml: listener.silense: unknown key (did you mean 'silence'?)"
    )
