"""Voice in through a virtual microphone: a private PulseAudio server whose `mic` source plays
WAV files (tests/virtual_mic.py), Mimika speaking through the `pulse` sink into another
null sink that is looped back into the microphone at -10 dB, as a loudspeaker in the room.

"hello" is heard and answered; speaking over Mimika interrupts it, and the barge-in is the
user's speech onset; Mimika's own voice, heard back for 20 s, barges in never (the 2-minute
run is tools/bench_listen.py)."""

from __future__ import annotations

import time
from pathlib import Path

import budgets
import numpy as np
import pytest
from pulse_server import PulseServer, require_pulse
from test_listen_wav import PHRASES, SAMPLES
from virtual_mic import (
    Session,
    VirtualMic,
    capture_time_of,
    espeak_wav,
    require_paplay,
    speech_span,
    wait_for,
)

from mimika.pipeline.audio import read_wav, write_wav
from mimika.plugins.assistant.events import UtteranceFinished, UtteranceStarted
from mimika.plugins.listen.sources import _resample

pytestmark = budgets.MICROPHONE

WAIT = 60.0
USER_LEVEL = 0.25
"""Peak 10 ms RMS of the user's voice at the microphone: about Mimika's own at its loudest."""
LONG = (
    "Once upon a time there was a small wooden puppet who wanted to be a real boy, and every "
    "day he walked to the old village school and listened to the teacher tell long stories."
)


@pytest.fixture(scope="module")
def mic():
    require_pulse()
    require_paplay()
    server = PulseServer().start()
    virtual = VirtualMic(server)
    virtual.echo(gain_db=-10.0)
    try:
        yield virtual
    finally:
        virtual.close()
        server.stop()


def test_hello_is_heard_and_answered(mic, tmp_path):
    hello = espeak_wav(tmp_path / "hello.wav", "Hello.")
    with Session("rules", use="pocketsphinx", phrases=PHRASES) as session:
        player = mic.say(hello)
        wait_for(lambda: any(line.startswith("mimika> Hello!") for line in session.lines), WAIT, "the answer")
        player.wait(WAIT)
    assert session.lines[0] == "you> hello"
    assert session.chat.voice is not None and session.chat.voice.barge_ins == 0


def user_voice(tmp_path) -> tuple[np.ndarray, Path]:
    """The human clip where ../shared is here, else an espeak sentence: at 16 kHz, as loud as
    Mimika's own voice at its loudest (a user near the microphone, 10 dB over the echo)."""
    path = SAMPLES / "austen-0880.wav"
    if not path.is_file():
        path = espeak_wav(tmp_path / "user.wav", "Stop, please. I have a question.", voice="en-us+m3")
    samples, rate = read_wav(path)
    voice = _resample(samples, rate) if rate != 16000 else samples
    block = voice[: len(voice) // 160 * 160].reshape(-1, 160)
    voice = voice * (USER_LEVEL / float(np.sqrt(np.mean(block**2, axis=1)).max()))
    write_wav(tmp_path / "user-level.wav", voice, 16000)
    return voice.astype(np.float32), tmp_path / "user-level.wav"


def test_speaking_over_mimika_interrupts_it(mic, tmp_path):
    voice, path = user_voice(tmp_path)
    onset_in_file, end_in_file = speech_span(voice, 16000)
    with Session("echo", typed=LONG + "\n") as session:
        wait_for(lambda: session.started(), WAIT, "Mimika to start speaking")
        wait_for(
            lambda: session.assistant.now() > session.started()[0].time + 2.0, WAIT, "two seconds of speech"
        )
        played = time.monotonic()
        player = mic.say(path)
        wait_for(lambda: session.listener.barge_ins, WAIT, "a barge-in")
        wait_for(lambda: any(isinstance(e, UtteranceFinished) for e in session.events), WAIT, "the interrupt")
        player.wait(WAIT)
        wait_for(lambda: any(line.startswith("you> ") for line in session.lines), WAIT, "the user's words")
        onset = capture_time_of(session.listener, voice, onset_in_file, played)
        end = capture_time_of(session.listener, voice, end_in_file, played)
    barge = session.listener.barge_ins[0]
    finished = next(e for e in session.events if isinstance(e, UtteranceFinished))
    assert finished.state == "cancelled", "the reply was not interrupted"
    # one barge-in over the story; one raised after the first transcript is over Mimika's reply
    # to it (the recognizer ended the utterance at a pause and the user went on speaking)
    first_final = session.finals[0].mono if session.finals else float("inf")
    over_story = [b for b in session.listener.barge_ins if b.mono < first_final]
    # and every barge-in came while Mimika spoke (the chat counts only those)
    assert session.chat.voice is not None and session.chat.voice.barge_ins == len(session.listener.barge_ins)
    after_onset = [round(b.onset - onset, 2) for b in over_story]
    assert len(after_onset) == 1, (
        f"barge-ins at {after_onset} s from the user's onset (speech ends at {end - onset:.2f} s); "
        f"chat {session.lines}; events {[(type(e).__name__, round(e.time, 2)) for e in session.events if hasattr(e, 'time')]}"
    )
    # the barge-in is the user's onset (the onset found here is where the voice passes a fifth
    # of its peak; the gate may hear it rise a little earlier), found before the user stopped
    assert barge.onset == pytest.approx(onset, abs=0.15)
    assert barge.mono < end
    print(f"barge-in {1000 * (barge.mono - onset):.0f} ms after the user's onset")


def test_mimikas_own_voice_does_not_barge_in(mic):
    """20 s of Mimika's voice heard back by the microphone: no barge-in, nothing transcribed."""
    text = " ".join([LONG] * 3)
    with Session("echo", typed=text + "\n") as session:
        wait_for(lambda: session.started(), WAIT, "Mimika to start speaking")
        first = session.started()[0].time
        wait_for(lambda: session.assistant.now() > first + 20.0, 3 * WAIT, "20 s of speech")
        samples, _, _ = session.listener.captured_audio()
    heard = samples.astype(np.float32) / 32768.0
    loud = float(np.sqrt(np.mean(heard[-16000 * 15 :] ** 2)))
    seconds = [
        round(float(np.sqrt(np.mean(heard[i : i + 16000] ** 2))), 3) for i in range(0, len(heard), 16000)
    ]
    states = [
        (type(e).__name__, getattr(e, "state", None), round(getattr(e, "time", 0), 2))
        for e in session.events
        if isinstance(e, (UtteranceStarted, UtteranceFinished))
    ]
    assert loud > 0.005, (
        f"the microphone did not hear Mimika (RMS {loud:.4f}, per second {seconds}, {states})"
    )
    assert session.listener.barge_ins == []
    assert not [line for line in session.lines if line.startswith("you> ")]
    assert session.listener.gate is not None and session.listener.gate.gain < 0.9  # it learnt the echo


def test_the_portaudio_source_hears_too(mic, tmp_path):
    """source: sounddevice (PortAudio, here through ALSA's pulse plugin to the same server)."""
    from mimika.pipeline.plugins import load_registry
    from mimika.plugins.assistant.listening import build_listener

    mic._pactl("set-default-source", "mic.monitor")
    hello = espeak_wav(tmp_path / "hello.wav", "Hello.")
    listener = build_listener(
        load_registry(), None, {"use": "pocketsphinx", "source": "sounddevice", "phrases": PHRASES}
    )
    finals: list = []
    listener.start(lambda event: finals.append(event.text) if event.kind == "final" else None)
    try:
        player = mic.say(hello)
        wait_for(lambda: "hello" in finals, WAIT, "hello through PortAudio")
        player.wait(WAIT)
    finally:
        listener.close()
