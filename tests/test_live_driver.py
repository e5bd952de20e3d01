"""The live driver with real small stages (tests/testdist) on the wall-paced null sink:
one session timeline, callbacks when heard, interrupt, faults, clean shutdown."""

from __future__ import annotations

import _thread
import itertools
import signal
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
from mimika_testplugin import OpenMapper, ToneSynthesizer, TriangleAnimator

from mimika.pipeline.errors import ConfigError, StageError
from mimika.pipeline.events import AudioChunk, Event, Word
from mimika.pipeline.live import LiveConfig, LiveDriver
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import Scene
from mimika.pipeline.stages import BuildContext
from mimika.pipeline.text import MarkedText
from mimika.plugins.core.null_renderer import NullRenderer
from mimika.plugins.core.sinks import NullSink


class StreamingTone(ToneSynthesizer):
    """The tone synthesizer, but audio first and each word's events as its audio goes out,
    the way a streaming engine interleaves them; `fail_after` raises mid-stream."""

    fail_after: int | None = None

    def synthesize(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        items = list(super().synthesize(text))
        chunks = [i for i in items if isinstance(i, AudioChunk)]
        events = sorted((i for i in items if not isinstance(i, AudioChunk)), key=lambda e: e.start)
        for n, chunk in enumerate(chunks):
            if self.fail_after is not None and n >= self.fail_after:
                raise RuntimeError("engine crashed")
            yield chunk
            while events and events[0].start * self.sample_rate < chunk.end_sample:
                yield events.pop(0)
        yield from events


class RefusingTone(StreamingTone):
    """Streams two chunks of a text that says "refuse", then raises StageError for it."""

    def synthesize(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        chunks = 0
        for item in super().synthesize(text):
            if "refuse" in text.text and chunks == 2:
                raise StageError("tone: this text is refused")
            chunks += isinstance(item, AudioChunk)
            yield item


class IdleMapper(OpenMapper):
    """Writes a blink key on every advance, so forgetting old keys is visible."""

    def __init__(self, config=None, context=None) -> None:
        super().__init__(config, context)
        self.advanced: list[float] = []

    def new_track(self):
        from mimika.pipeline.track import FaceTrack

        track = FaceTrack(["open", "joy", "blink"])
        for channel in track.channels:
            track.add_key(channel, 0.0, 0.0)
        return track

    def advance(self, until: float) -> None:
        if not self.advanced or until > self.advanced[-1]:
            self.track.add_key("blink", until, float(len(self.advanced) % 2))
            self.advanced.append(until)


class BrokenWindow(NullRenderer):
    def open(self, scene: Scene) -> None:
        raise RuntimeError("cannot connect to display :99")


def make(renderer="null", synth=None, mapper=None, **config) -> LiveDriver:
    renderer = NullRenderer() if renderer == "null" else renderer
    return LiveDriver(
        synth or StreamingTone(),
        mapper or OpenMapper(),
        TriangleAnimator(),
        renderer,
        NullSink(),
        LiveConfig(fps=100, **config),
    )


def no_driver_threads() -> bool:
    return not [t for t in threading.enumerate() if t.name.startswith("mimika-")]


def test_utterances_share_one_timeline_and_events_are_shifted():
    driver = make()
    words: list[tuple[int, Word, float]] = []
    order: list[str] = []
    driver.on("word", lambda u, w: words.append((u.id, w, driver.sink.clock.now())))
    driver.on("utterance_started", lambda u: order.append(f"start {u.id}"))
    driver.on("utterance_finished", lambda u: order.append(f"end {u.id} {u.state}"))
    with driver:
        first, second = driver.say("one two"), driver.say("three four")
        assert second.wait(5) and first.done()
        time.sleep(0.05)
    assert first.state == second.state == "done"
    assert second.start_sample == first.end_sample, "the second utterance does not follow the first"
    assert order == ["start 1", "end 1 done", "start 2", "end 2 done"]
    assert [w.text for _, w, _ in words] == ["one", "two", "three", "four"]
    # events on the session timeline: the tone's words are 0.25 s apart from the utterance start
    second_words = [w for uid, w, _ in words if uid == 2]
    assert second_words[0].start == pytest.approx(second.start, abs=1e-9)
    assert second_words[1].start == pytest.approx(second.start + 0.25, abs=1e-9)
    # fired when heard: never early, within a few frames
    for _, word, heard_then in words:
        assert word.start <= heard_then + 1e-3 < word.start + 0.08
    # the mapper saw the shifted phonemes: the mouth is open during the second utterance's first word
    track = driver.mapper.track
    assert track.value("open", second.start + 0.1) > 0.1
    assert driver.underruns == 0 and no_driver_threads()


class SlowRenderer(NullRenderer):
    """A frame that takes 150 ms: a big window on a slow machine."""

    def draw(self, mesh, time_: float) -> None:
        time.sleep(0.15)
        super().draw(mesh, time_)


def test_words_are_raised_when_heard_even_when_frames_are_slow():
    driver = make(renderer=SlowRenderer())
    heard: list[tuple[Word, float]] = []
    driver.on("word", lambda u, w: heard.append((w, driver.sink.clock.now())))
    with driver:
        assert driver.say("one two three four five six").wait(10)
    assert [w.text for w, _ in heard] == ["one", "two", "three", "four", "five", "six"]
    lateness = sorted(now - word.start for word, now in heard)
    assert lateness[0] >= -1e-3, "a word was raised before it was heard"
    # Raised with the 150 ms frames, words would be late by 75 ms on average and rarely under
    # 30 ms; raised by the clock, they are late only by the cue thread's wake-up, which a busy
    # machine can stretch now and then (one of six by 50 ms was seen), so the median decides.
    assert lateness[len(lateness) // 2] < 0.03, (
        f"words were raised with the frames, not the clock: {lateness}"
    )
    assert lateness[-1] < 0.15, f"a word waited for a frame: {lateness}"


def test_first_sample_reaches_the_sink_quickly():
    with make() as driver:
        handle = driver.say("hello")
        handle.wait(5)
    assert handle.first_write_at - handle.said_at < 0.06


def test_interrupt_fades_audio_cancels_the_queue_and_eases_the_face():
    driver = make(ease=0.1)
    with driver:
        speaking = driver.say("a long line of many many words to be cut short")
        queued = driver.say("never heard")
        while driver.sink.clock.now() < (speaking.start or 9) + 0.3:
            time.sleep(0.01)
        driver.interrupt()
        buffer = driver.sink.buffer
        assert buffer.end - buffer.cursor <= int(0.03 * driver.sample_rate)
        assert speaking.state == "cancelled" and queued.state == "cancelled"
        t0 = driver._ease.t0
        neutral = driver.animator.mesh_at(t0 + 0.1 + 1e-3).vertices[0][2, 1]
        assert neutral == pytest.approx(-0.2), "the mouth is not back to neutral after the ease"
        old = driver._ease.old
        assert driver._ease.value("open", t0) == pytest.approx(old.value("open", t0)), "the face jumped"
        for k in range(1, 10):  # on the way from the speaking pose to neutral (0), never beyond
            t = t0 + k * 0.01
            assert 0.0 <= driver._ease.value("open", t) <= old.value("open", t) + 1e-9
        after = driver.say("again")
        assert after.wait(5) and after.state == "done"
    assert after.start_sample >= speaking.start_sample


def test_an_interrupt_while_the_speech_thread_takes_an_utterance_still_cancels_it():
    """The race the assistant's server hit: the speech thread had taken the utterance off the
    queue (so the interrupt's drain missed it) but not yet begun it; it must end cancelled,
    never stay queued with nobody to finish it."""
    from mimika.pipeline.live.speaker import SpeechWorker

    driver = make()  # not started: this test is the speech thread
    utterance = driver.say("taken, then overtaken")
    assert driver._queue.get_nowait() is utterance  # what the speech thread does first
    driver.interrupt()
    SpeechWorker(driver)._speak(utterance)
    assert utterance.state == "cancelled" and utterance.done() and not driver._playing
    driver.close()


def test_synthesizer_failing_mid_stream_stops_cleanly_with_one_line():
    synth = StreamingTone()
    synth.fail_after = 3
    driver = make(synth=synth)
    errors = []
    driver.on("error", lambda u, e: errors.append((u, e)))
    driver.start()
    handle = driver.say("this will break")
    with pytest.raises(StageError, match="mid-utterance: RuntimeError: engine crashed"):
        handle.wait(5)
    driver.close()
    assert driver.error is not None and "\n" not in str(driver.error)
    assert errors == [(None, driver.error)]
    assert driver.sink.buffer is None, "the sink was not closed"
    assert no_driver_threads()
    assert driver.say("after").state == "failed"


def test_a_text_the_synthesizer_refuses_fails_alone_and_the_next_is_spoken():
    """Real espeak: a text of markers only is a ConfigError for that utterance, not the driver."""
    registry = load_registry()
    factory = registry.get("synthesizer", "espeak").factory
    synth = factory(factory.Config(), BuildContext(registry=registry))
    driver = LiveDriver(synth, OpenMapper(), TriangleAnimator(), None, NullSink(), LiveConfig(fps=100))
    errors, finished, words = [], [], []
    driver.on("error", lambda u, e: errors.append((u, e)))
    driver.on("utterance_finished", lambda u: finished.append((u.id, u.state)))
    driver.on("word", lambda u, w: words.append((u.id, w.text)))
    with driver:
        refused, spoken = driver.say("[joy]"), driver.say("Hello there.")
        with pytest.raises(ConfigError, match="only markers"):
            refused.wait(10)
        assert spoken.wait(10)
        assert driver.error is None
    assert refused.state == "failed" and refused.start_sample is None, "the refused text took timeline"
    assert errors == [(refused, refused.error)] and "\n" not in str(refused.error)
    assert finished == [(refused.id, "failed"), (spoken.id, "done")]
    assert spoken.state == "done" and [text for uid, text in words if uid == spoken.id] == ["Hello", "there"]
    # OpenMapper opens the mouth to 0.2 for espeak's phonemes (its symbols are not single vowels)
    mouth = [driver.mapper.track.value("open", spoken.start + k * 0.01) for k in range(50)]
    assert max(mouth) > 0.1, "the face did not speak the utterance after the refused one"
    assert driver.underruns == 0 and no_driver_threads()


def test_a_refusal_after_some_audio_lets_that_audio_play_and_the_next_follow():
    driver = make(synth=RefusingTone())
    errors = []
    driver.on("error", lambda u, e: errors.append((u, e)))
    with driver:
        refused, after = driver.say("please refuse this line"), driver.say("after")
        with pytest.raises(StageError, match="this text is refused"):
            refused.wait(5)
        assert after.wait(5) and after.state == "done" and driver.error is None
    audio_end = refused.start_sample + 2 * ToneSynthesizer.Config().chunk  # the two chunks written
    first_word_end = refused.start_sample + round(0.2 * ToneSynthesizer.sample_rate)  # fed with them
    assert refused.state == "failed" and refused.end_sample == max(audio_end, first_word_end)
    assert after.start_sample >= audio_end, "the next utterance overlaps the refused one's audio"
    assert errors == [(refused, refused.error)]
    assert driver.underruns == 0 and no_driver_threads()


def test_renderer_that_cannot_open_stops_everything():
    driver = make(renderer=BrokenWindow())
    with pytest.raises(StageError, match=r"could not open: RuntimeError: cannot connect.*renderer.use: null"):
        driver.start()
    assert driver.sink.buffer is None and no_driver_threads()


def test_ctrl_c_in_run_joins_threads_and_closes_streams():
    """interrupt_main() does nothing where SIGINT is ignored (a suite started with `&` from a
    script), so the test installs Python's own handler, as an interactive process has."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    driver = make()
    driver.say("talking while the user presses control c")
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    started = time.monotonic()
    try:
        driver.run()
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - started < 3
    assert driver.sink.buffer is None and no_driver_threads()


def test_idle_life_advances_and_old_keys_are_forgotten():
    mapper = IdleMapper()
    driver = make(mapper=mapper, history=0.2, horizon=0.1)
    with driver:
        time.sleep(1.5)
        now = driver.sink.clock.now()
        keys = mapper.track.key_count()
    assert len(mapper.advanced) > 20
    assert mapper.advanced[-1] == pytest.approx(now + 0.1, abs=0.06)
    assert keys < 40, f"{keys} keys kept: forget_before is not called"


def test_headless_without_renderer_and_threads_calling_say():
    stages = (StreamingTone(), OpenMapper(), TriangleAnimator())
    driver = LiveDriver(*stages, None, NullSink(), LiveConfig(fps=50))
    handles = []
    lock = threading.Lock()

    def speaker(n: int) -> None:
        handle = driver.say(f"word{n}")
        with lock:
            handles.append(handle)

    with driver:
        threads = [threading.Thread(target=speaker, args=(n,)) for n in range(6)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        for handle in handles:
            assert handle.wait(10)
        record = list(driver.frame_log)
    spans = sorted((h.start_sample, h.end_sample) for h in handles)
    assert len({h.id for h in handles}) == 6
    assert all(a[1] <= b[0] for a, b in itertools.pairwise(spans)), "utterances overlap on the timeline"
    assert driver.frames > 0 and record == []


def test_frame_log_offsets_on_the_null_sink(tmp_path):
    driver = make(frame_log=str(tmp_path / "frames.jsonl"))
    with driver:
        driver.say("one two three").wait(5)
    offsets = np.array([drawn - heard for drawn, _, heard in driver.frame_log])
    assert abs(np.median(offsets)) < 0.005 and np.percentile(np.abs(offsets), 95) < 0.015
    assert (tmp_path / "frames.jsonl").read_text().count("\n") == len(offsets) + 1


def test_set_emotion_reaches_the_face_and_the_callbacks():
    from mimika.pipeline.errors import ConfigError

    driver = make()
    seen = []
    driver.on("emotion", lambda u, e: seen.append((u, e.name, e.intensity)))
    with driver:
        emotion = driver.set_emotion("happy", 0.5)
        with pytest.raises(ConfigError, match="unknown emotion 'glee'"):
            driver.set_emotion("glee")
        time.sleep(0.1)
        value = driver.mapper.track.value("joy", emotion.start + 0.01)
    assert emotion.name == "joy" and value == pytest.approx(0.5)
    assert seen == [(None, "joy", 0.5)]


def test_mimika_say_headless_and_ctrl_c(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    profile = tmp_path / "tone-live.yaml"
    profile.write_text(
        "synthesizer: {use: tone}\nmapper: {use: open}\nanimator: {use: triangle}\n"
        "renderer: {use: 'null', fps: 30}\naudio: {use: 'null'}\n"
    )
    command = [sys.executable, "-m", "mimika.pipeline", "-v", "say", "--profile", str(profile)]
    done = subprocess.run([*command, "one two"], capture_output=True, text=True, timeout=60, env=os.environ)
    assert done.returncode == 0, done.stderr
    assert "spoke 0.50 s" in done.stderr and "0 underruns" in done.stderr
    long_text = " ".join(["word"] * 40)
    process = subprocess.Popen([*command, long_text], stderr=subprocess.PIPE, text=True, env=os.environ)
    time.sleep(2.0)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=15)
    assert process.returncode == 130 and "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines()[-1] in ("mimika: interrupted", "mimika: aborted")


def test_an_utterance_of_no_length_starts_before_it_finishes():
    """A lone marker: start, its emotion and its end fall on one instant, in that order;
    and a finish comes before the next utterance's start at the same instant."""
    import threading as _threading

    from mimika.pipeline.events import Emotion
    from mimika.pipeline.live import Utterance
    from mimika.pipeline.live.callbacks import Callbacks
    from mimika.pipeline.live.cues import CueDispatcher
    from mimika.pipeline.text import parse_marked_text

    lone, next_one = (Utterance(n, parse_marked_text("x"), None) for n in (1, 2))
    for utterance, (start, end) in zip((lone, next_one), ((100, 100), (100, 300)), strict=True):
        utterance.sample_rate, utterance.start_sample, utterance.end_sample = 100, start, end
    playing, ended = [lone, next_one], []
    callbacks = Callbacks()
    order: list[str] = []
    for name in ("utterance_started", "emotion", "utterance_finished"):
        callbacks.on(name, lambda u, *rest, name=name: order.append(f"{name} {u.id}"))

    def end(utterance, state):  # as the driver's _end: done, and announced in the same queue
        ended.append(utterance)
        utterance._done.set()
        callbacks.emit("utterance_finished", utterance)

    cues = CueDispatcher(_threading.RLock(), playing, callbacks, end)
    cues.add(1.0, "emotion", lone, Emotion(1.0, "joy", 0.5))
    callbacks.start()
    cues.tick(1.0)
    callbacks.close()
    assert order == ["utterance_started 1", "emotion 1", "utterance_finished 1", "utterance_started 2"]
    assert ended == [lone]
