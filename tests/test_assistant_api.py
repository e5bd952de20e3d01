"""The Assistant Python API on the real stages (assistant-headless: espeak-ng, visemes, nurbs,
null renderer), speaking into a WAV sink."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from mimika.pipeline.audio import read_wav
from mimika.pipeline.errors import ConfigError
from mimika.plugins.assistant import Assistant
from mimika.plugins.assistant.events import EmotionChanged, UtteranceFinished, UtteranceStarted, WordSpoken


def test_say_queue_cancel_interrupt_emotion_and_events(tmp_path):
    wav = tmp_path / "api.wav"
    face = Assistant.from_profile("assistant-headless", ["audio.use=wav", f"audio.path={wav}"])
    words: list[WordSpoken] = []
    face.on("word", words.append)
    streamed: list[object] = []
    reader = threading.Thread(target=lambda: streamed.extend(face.events()), daemon=True)
    with face:
        reader.start()
        first = face.say("[joy 60%] Hello! Nice to see you.")
        second = face.say("This one is cancelled before it starts.")
        third = face.say("And this sentence is heard.")
        assert (first.id, second.id, third.id) == (first.id, first.id + 1, first.id + 2)
        assert face.pending() == 3
        assert face.cancel(second.id) and not face.cancel(second.id)
        assert first.wait(15) and third.wait(15)
        assert (first.state, second.state, third.state) == ("done", "cancelled", "done")

        long = face.say("A long sentence that is interrupted as soon as its first word is heard.")
        while not any(w.id == long.id for w in words):
            long.wait(0.01)
        face.interrupt()
        assert long.wait(5) and long.state == "cancelled"

        face.set_emotion("surprise", 0.8)
        settle = face.now() + 0.5
        while face.now() < settle:
            long.wait(0.05)
        track = face.driver.mapper.track
        assert track.value("surprise", face.now()) == pytest.approx(0.8)
        assert track.value("joy", face.now()) == pytest.approx(0.0)
        with pytest.raises(ConfigError, match="unknown emotion 'glee'"):
            face.set_emotion("glee")
        with pytest.raises(ConfigError, match="nothing to say"):
            face.say("[joy]")
        with pytest.raises(ConfigError, match="column 2: unknown emotion 'jy'"):
            face.say("[jy] hi")
    reader.join(timeout=5)
    assert not reader.is_alive()  # events() ended when the assistant closed

    kinds = [(type(e).__name__, getattr(e, "id", None)) for e in streamed]
    assert ("UtteranceStarted", second.id) not in kinds
    finished = {e.id: e.state for e in streamed if isinstance(e, UtteranceFinished)}
    assert finished == {first.id: "done", second.id: "cancelled", third.id: "done", long.id: "cancelled"}
    started = [e for e in streamed if isinstance(e, UtteranceStarted)]
    assert [e.id for e in started] == [first.id, third.id, long.id]
    assert started[0].text == "Hello! Nice to see you." and 0 <= started[0].latency < 1.0
    assert [w.text for w in words if w.id == third.id] == ["And", "this", "sentence", "is", "heard"]
    emotions = [(e.id, e.name, e.intensity) for e in streamed if isinstance(e, EmotionChanged)]
    assert emotions == [(first.id, "joy", 0.6), (None, "surprise", 0.8)]
    assert all(e.clock >= e.time - 1e-3 for e in words)  # raised when heard, never before

    samples, rate = read_wav(wav)
    heard = (third.end - first.start) if third.end and first.start else 0
    assert len(samples) / rate > heard > 2.0
    assert float(np.abs(samples).max()) > 0.1


def test_set_emotion_while_speaking_is_announced_once():
    face = Assistant.from_profile("assistant-headless")
    emotions: list[EmotionChanged] = []
    words: list[WordSpoken] = []
    face.on("emotion", emotions.append)
    face.on("word", words.append)
    with face:
        spoken = face.say("A fairly long sentence, so that the emotion changes while it is heard.")
        while not words:
            spoken.wait(0.01)
        face.set_emotion("surprise", 0.8)
        assert spoken.wait(15)
    assert [(e.id, e.name, e.intensity) for e in emotions] == [(None, "surprise", 0.8)]
