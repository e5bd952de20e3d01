"""Voice-in figures: word error rate, the latency budget, barge-in latency, false barge-ins.

    python tools/bench_listen.py                     # all of it (about 6 minutes here)
    python tools/bench_listen.py --seconds 20 --trials 3   # a quick look
    python tools/bench_listen.py --listeners whisper --seconds 120   # one listener

Every figure for each of --listeners (whisper and pocketsphinx, side by side in one run):
- WER (WAV files; pocketsphinx with its general en-us language model): the two human clips
  of ../shared/speech-samples, 20 espeak sentences (voice en-us+f2, 150 wpm) and the same
  20 in Piper's voice (where the piper extra is installed); for pocketsphinx also the demo
  rules' phrases through the phrase grammar (whisper needs none).
- Latency, on a private PulseAudio server with a virtual microphone (tests/virtual_mic.py:
  a null sink whose monitor is the microphone, Mimika's voice looped back into it at -10 dB):
  a question is played into the microphone, the `rules` responder answers, the `pulse` sink
  plays. Measured from the end of the user's speech (found by cross-correlating the played
  file with what the microphone captured) to the final transcript, to the first reply
  sentence handed to say(), and to its first sample heard (the sink's clock).
- Barge-in: the user (the human clip, as loud as Mimika's loudest) speaks two seconds into
  a long reply; from the user's speech onset to interrupt() being called (the 20 ms fade
  then ends about 28 ms later, tools/bench_live.py).
- False barge-ins: Mimika speaks for --seconds with its voice looped back, nobody else.
Each figure is the median (and p95) of the trials in this run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests")]

from speech import SENTENCES, word_errors  # noqa: E402
from virtual_mic import espeak_wav  # noqa: E402

from mimika.pipeline.audio import read_wav, write_wav  # noqa: E402

SAMPLES = ROOT.parent / "shared" / "speech-samples"
QUESTIONS = ["Hello.", "How are you?", "Tell me a joke.", "What is your name?", "Thank you."]
PHRASES = ["hello", "how are you", "tell me a joke", "what is your name", "thank you", "goodbye"]
LONG = (
    "Once upon a time there was a small wooden puppet who wanted to be a real boy, and every "
    "day he walked to the old village school and listened to the teacher tell long stories."
)
USER_LEVEL = 0.25


def words(text: str) -> list[str]:
    """Lower case, no punctuation, "Mr." as "mister" (the human clips' references spell it out)."""
    plain = "".join(c if c.isalnum() or c in " '" else " " for c in text.lower()).split()
    return ["mister" if w == "mr" else w for w in plain if w]


def piper_wav(path: Path, text: str) -> Path | None:
    """`text` in Piper's voice, or None where the piper extra is not installed."""
    try:
        from mimika.pipeline.api import AudioChunk, concat_chunks
        from mimika.plugins.piper.synth import PiperSynthesizer
    except ImportError:
        return None
    global _PIPER
    _PIPER = _PIPER or PiperSynthesizer()
    chunks = [i for i in _PIPER.synthesize(text) if isinstance(i, AudioChunk)]
    write_wav(path, concat_chunks(chunks), _PIPER.sample_rate)
    return path


_PIPER = None


def transcribe(path: Path, **options: object) -> str:
    from mimika.pipeline.plugins import load_registry
    from mimika.plugins.assistant.listening import build_listener

    listener = build_listener(
        load_registry(), None, {"source": "wav", "path": str(path), "realtime": False, **options}
    )
    said: list[str] = []
    listener.start(lambda e: said.append(e.text) if e.kind == "final" else None)
    listener.join(120)
    listener.close()
    return " ".join(said)


def wer_section(tmp: Path, listener: str) -> None:
    print(
        f"word error rate, the {listener} listener (pocketsphinx: general en-us language model unless said)"
    )

    def rate(pairs: list[tuple[str, Path]], **options: object) -> tuple[int, int]:
        errors = total = 0
        for text, wav in pairs:
            ref, hyp = words(text), words(transcribe(wav, **settings(listener), **options))
            errors, total = errors + word_errors(ref, hyp), total + len(ref)
        return errors, total

    if SAMPLES.is_dir():
        errors = total = 0
        for clip in ("austen-0870", "austen-0880"):
            ref = words((SAMPLES / f"{clip}.txt").read_text())
            hyp = words(transcribe(SAMPLES / f"{clip}.wav", **settings(listener)))
            errors, total = errors + word_errors(ref, hyp), total + len(ref)
            print(f"  {clip}: {word_errors(ref, hyp) / len(ref):.3f}  ({' '.join(hyp)!r})")
        print(f"  human clips together: {errors / total:.3f} ({errors}/{total} words)   (goal <= 0.10)")
    else:
        print(f"  (human clips skipped: {SAMPLES} is not here)")
    espeak = [(s, espeak_wav(tmp / f"s{i}.wav", s)) for i, s in enumerate(SENTENCES)]
    errors, total = rate(espeak)
    print(
        f"  20 espeak sentences (en-us+f2, 150 wpm): {errors / total:.3f} ({errors}/{total} words)   (goal <= 0.10)"
    )
    voiced = [(s, piper_wav(tmp / f"p{i}.wav", s)) for i, s in enumerate(SENTENCES)]
    if all(wav is not None for _, wav in voiced):
        errors, total = rate([(s, wav) for s, wav in voiced if wav is not None])
        print(
            f"  20 Piper sentences (en_US-joe-medium): {errors / total:.3f} ({errors}/{total} words)   (goal <= 0.10)"
        )
    if settings(listener)["use"] == "pocketsphinx":
        questions = [(q, espeak_wav(tmp / f"q{i}.wav", q)) for i, q in enumerate(QUESTIONS)]
        errors, total = rate(questions, phrases=PHRASES)
        print(f"  {len(QUESTIONS)} espeak questions, phrase grammar of {len(PHRASES)}: {errors / total:.3f}")


def settings(listener: str) -> dict[str, object]:
    """The listener section of a spec: "whisper", or with settings, "whisper+speculate=0"."""
    name, *pairs = listener.split("+")
    out: dict[str, object] = {"use": name}
    for pair in pairs:
        key, _, value = pair.partition("=")
        out[key] = yaml.safe_load(value)
    return out


def listening(listener: str) -> dict[str, object]:
    """A Session's listener settings: pocketsphinx with the phrase grammar, whisper as it is."""
    section = settings(listener)
    return {**section, "phrases": PHRASES} if section["use"] == "pocketsphinx" else section


def stats(values: list[float]) -> str:
    ms = sorted(1000 * v for v in values)
    p95 = ms[min(len(ms) - 1, round(0.95 * (len(ms) - 1)))]
    return f"median {statistics.median(ms):.0f} ms, p95 {p95:.0f} ms (n={len(ms)})"


def level(path: Path, tmp: Path) -> tuple[np.ndarray, Path]:
    """The file at 16 kHz, as loud as Mimika's loudest (a user near the microphone)."""
    from mimika.plugins.listen.sources import _resample

    samples, rate = read_wav(path)
    voice = _resample(samples, rate) if rate != 16000 else samples
    blocks = voice[: len(voice) // 160 * 160].reshape(-1, 160)
    voice = (voice * (USER_LEVEL / float(np.sqrt(np.mean(blocks**2, axis=1)).max()))).astype(np.float32)
    out = tmp / f"level-{path.stem}.wav"
    write_wav(out, voice, 16000)
    return voice, out


def latency_section(mic, tmp: Path, trials: int, listener: str) -> None:
    from virtual_mic import Session, capture_time_of, speech_span, wait_for

    files = [level(espeak_wav(tmp / f"ask{i}.wav", q), tmp) for i, q in enumerate(QUESTIONS)]
    to_final, to_say, to_heard = [], [], []
    missed = 0
    with Session("rules", **listening(listener)) as session:
        for trial in range(trials):
            voice, path = files[trial % len(files)]
            _, end_in_file = speech_span(voice, 16000)
            before = len(session.started())
            played = time.monotonic()
            mic.say(path).wait(60)
            try:
                wait_for(lambda before=before: len(session.started()) > before, 20, "the reply")
            except AssertionError:
                heard = [e.text for e in session.finals if e.mono >= played]
                print(f"  (trial {trial}: no reply; heard {heard!r})")
                missed += 1
                continue
            started = session.started()[before]
            final = next(e for e in session.finals if e.mono >= played)
            try:
                end = capture_time_of(session.listener, voice, end_in_file, played)
            except AssertionError as exc:
                print(f"  (a trial left out: {exc})")
                wait_for(session.assistant.idle, 60, "the reply's end")
                continue
            said = started.first_sample_mono - started.latency
            heard = started.mono - (started.clock - started.time)
            to_final.append(final.mono - end)
            to_say.append(said - end)
            to_heard.append(heard - end)
            wait_for(session.assistant.idle, 60, "the reply's end")
    print(f"latency from the end of the user's speech ({listener} listener, rules responder, pulse sink)")
    print(f"  -> final transcript: {stats(to_final)}   (goal <= 600 ms)")
    print(f"  -> first reply sentence to say(): {stats(to_say)}")
    print(f"  -> its first sample heard: {stats(to_heard)}   (goal <= 700 ms)")
    print(f"  questions not answered: {missed} of {trials}")


def barge_section(mic, tmp: Path, trials: int, listener: str) -> None:
    from virtual_mic import Session, capture_time_of, speech_span, wait_for

    clip = SAMPLES / "austen-0880.wav"
    if not clip.is_file():
        clip = espeak_wav(tmp / "user.wav", "Stop, please. I have a question.", voice="en-us+m3")
    voice, path = level(clip, tmp)
    onset_in_file, _ = speech_span(voice, 16000)
    read, write = os.pipe()
    latencies, missed = [], 0
    with os.fdopen(write, "w") as typing, Session("echo", os.fdopen(read), **settings(listener)) as session:

        def story() -> list:
            return [e for e in session.started() if e.text.startswith("Once upon")]

        for _ in range(trials):
            barges, finals = len(session.listener.barge_ins), len(session.finals)
            typing.write(LONG + "\n")
            typing.flush()
            told = len(story())
            wait_for(lambda told=told: len(story()) > told, 60, "Mimika to tell the story")
            first = story()[-1].time
            wait_for(lambda first=first: session.assistant.now() > first + 2.0, 60, "two seconds of it")
            played = time.monotonic()
            mic.say(path).wait(60)
            try:
                wait_for(lambda barges=barges: len(session.listener.barge_ins) > barges, 5, "the barge-in")
            except AssertionError:
                missed += 1
                print("  (a trial with no barge-in)")
            else:
                barge = session.listener.barge_ins[barges]
                try:
                    latencies.append(
                        barge.mono - capture_time_of(session.listener, voice, onset_in_file, played)
                    )
                except AssertionError as exc:  # the onset cannot be placed: say so, and go on
                    print(f"  (a trial left out: {exc})")
            # the user's words are heard and spoken back (echo): let that end before the next
            wait_for(lambda finals=finals: len(session.finals) > finals, 60, "the user's words")
            time.sleep(0.5)
            wait_for(session.assistant.idle, 60, "the echo of the user's words")
    print(f"barge-in: user's speech onset -> interrupt(): {stats(latencies)} (+ ~28 ms to the fade's end)")
    print(f"  barge-ins missed: {missed} of {trials}")


def false_section(mic, seconds: float, listener: str) -> None:
    from virtual_mic import Session, wait_for

    text = " ".join([LONG] * max(1, round(seconds / 9) + 1))
    with Session("echo", text + "\n", **settings(listener)) as session:
        wait_for(lambda: session.started(), 60, "Mimika to speak")
        first = session.started()[0].time
        wait_for(lambda: session.assistant.now() > first + seconds, seconds * 3, "the session")
        barges, heard = len(session.listener.barge_ins), len(session.finals)
        gate = session.listener.gate
    minutes = seconds / 60
    print(
        f"false barge-ins, Mimika's voice looped back at -10 dB for {seconds:g} s: {barges} "
        f"({barges / minutes:.2f}/min); transcripts of its own voice: {heard}; learnt echo "
        f"delay {gate.echo_delay} s, gain {gate.gain:.3f}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="The false-barge-in session.")
    parser.add_argument("--trials", type=int, default=8, help="Latency and barge-in trials.")
    parser.add_argument("--skip-wer", action="store_true")
    parser.add_argument(
        "--listeners",
        default="whisper,pocketsphinx",
        help="Which listeners, side by side (comma-separated; settings after +: whisper+speculate=0).",
    )
    parser.add_argument("--only-false", action="store_true", help="Only the false-barge-in session.")
    args = parser.parse_args()
    from pulse_server import PulseServer, require_pulse
    from virtual_mic import VirtualMic, require_paplay

    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        listeners = [name.strip() for name in args.listeners.split(",") if name.strip()]
        if not args.skip_wer and not args.only_false:
            for listener in listeners:
                wer_section(tmp, listener)
        require_pulse()
        require_paplay()
        server = PulseServer().start()
        mic = VirtualMic(server)
        mic.echo(gain_db=-10.0)
        try:
            for listener in listeners:
                if not args.only_false:
                    latency_section(mic, tmp, args.trials, listener)
                    barge_section(mic, tmp, args.trials, listener)
                false_section(mic, args.seconds, listener)
        finally:
            mic.close()
            server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
