"""Alignment benchmark: how well `mimika align` times a recording, with and without its text.

    .venv/bin/python tools/bench_align.py            # the whole table (a few minutes)
    .venv/bin/python tools/bench_align.py --quick    # every 4th sentence

Measured:
- espeak-synthesized English (tools/lipsync_corpus.yaml's 43 sentences, each in another
  voice variant than the aligner's reference and at a rate from 130 to 230 wpm), clean, band-
  limited to telephone (300-3400 Hz, through 8 kHz) and with white noise at 20 dB SNR. The
  truth is espeak's own phoneme times. With text (espeak+DTW): |error| of every phoneme
  boundary, median and p90. With text (PocketSphinx): word boundaries. Without text
  (PocketSphinx phones): viseme-sequence edit distance against the truth's visemes (runs
  and silence collapsed, divided by the truth's length);
- Ukrainian (the corpus' 10, voice variants as above) by espeak+DTW;
- human speech, ../shared/speech-samples: word-boundary agreement with the reference
  alignments (PocketSphinx's own, so the PocketSphinx row measures self-consistency and the
  espeak+DTW row is the independent one);
- confidence: the lowest score of a matching text and the highest of another sentence's
  text on the same audio, which bound the refusal threshold (aligner.MIN_CONFIDENCE);
- speed: audio seconds per second of alignment, by the wall clock (on a shared machine, as
  loaded at the time) and by this process' CPU time (espeak's thread included).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sequences import collapse, edit_distance  # noqa: E402  (tools/ is this script's folder)

from mimika.pipeline.events import Phoneme, Word  # noqa: E402
from mimika.pipeline.text import parse_marked_text  # noqa: E402
from mimika.pipeline.visemes import phoneme_to_visemes  # noqa: E402
from mimika.plugins.align import aligner, espeak_dtw, features  # noqa: E402
from mimika.plugins.align.decode import load_audio, resample  # noqa: E402
from mimika.plugins.align.reference import speak  # noqa: E402

CORPUS = ROOT / "tools" / "lipsync_corpus.yaml"
SAMPLES = ROOT.parent / "shared" / "speech-samples"
VARIANTS = ("+m1", "+f3", "+m3", "+f2", "+m7", "+f4")


def telephone(x: np.ndarray, rate: int) -> np.ndarray:
    narrow = resample(x, rate, 8000)
    spectrum = np.fft.rfft(narrow)
    freqs = np.fft.rfftfreq(narrow.size, 1 / 8000)
    spectrum[(freqs < 300) | (freqs > 3400)] = 0
    return resample(np.fft.irfft(spectrum, narrow.size).astype(np.float32), 8000, rate)


def noisy(x: np.ndarray, snr_db: float = 20.0, seed: int = 0) -> np.ndarray:
    loud = np.abs(x) > 0.01 * np.abs(x).max()
    power = float(np.mean(x[loud] ** 2))
    noise = np.random.default_rng(seed).normal(0, np.sqrt(power / 10 ** (snr_db / 10)), x.size)
    return np.clip(x + noise, -1, 1).astype(np.float32)


CONDITIONS = {"clean": lambda x, r: x, "telephone": telephone, "noise 20 dB": lambda x, r: noisy(x)}


def boundary_errors(truth, got) -> list[float]:
    """|start differences| of the phonemes both list, matched by symbol: espeak at another rate
    may pause, or not, between words, so the two lists can differ by a pause."""
    import difflib

    a = [e for e in truth if isinstance(e, Phoneme)][1:]
    b = [e for e in got if isinstance(e, Phoneme)][1:]
    matcher = difflib.SequenceMatcher(a=[e.symbol for e in a], b=[e.symbol for e in b], autojunk=False)
    return [
        abs(a[m.a + k].start - b[m.b + k].start) for m in matcher.get_matching_blocks() for k in range(m.size)
    ]


def word_edges(events) -> np.ndarray:
    words = [e for e in events if isinstance(e, Word)]
    return np.array([t for w in words for t in (w.start, w.end)])


def word_errors(truth, got) -> list[float]:
    """|start| and |end| differences of the words both list, matched by their text (espeak's
    word events skip some words, e.g. a "the" after a vowel, and split numbers)."""
    import difflib

    a = [e for e in truth if isinstance(e, Word)]
    b = [e for e in got if isinstance(e, Word)]

    def key(w: Word) -> str:
        return w.text.strip().strip(".,").lower()

    matcher = difflib.SequenceMatcher(a=[key(w) for w in a], b=[key(w) for w in b], autojunk=False)
    out: list[float] = []
    for block in matcher.get_matching_blocks():
        for k in range(block.size):
            x, y = a[block.a + k], b[block.b + k]
            out += [abs(x.start - y.start), abs(x.end - y.end)]
    return out


def viseme_seq(events) -> list[str]:
    return collapse(
        [v for e in events if isinstance(e, Phoneme) for v in phoneme_to_visemes(e.symbol, e.alphabet)]
    )


def normalized_edit_distance(a: list[str], b: list[str]) -> float:
    return edit_distance(a, b) / max(1, len(a))


class Timer:
    def __init__(self) -> None:
        self.audio = 0.0
        self.spent = 0.0
        self.cpu = 0.0

    def run(self, seconds: float, fn, *args):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn(*args)
        self.spent += time.perf_counter() - t0
        self.cpu += time.process_time() - c0
        self.audio += seconds
        return out

    def speed(self) -> str:
        """Real time factor by the wall clock (as loaded) and by this process' CPU time."""
        return f"{self.audio / max(self.spent, 1e-9):.1f} (CPU time {self.audio / max(self.cpu, 1e-9):.1f})"


def print_table(rows: list[tuple[str, str, str, str]]) -> None:
    print("| speech | measure | median ms \\| p90 ms (or distance) | n |")
    print("| --- | --- | --- | --- |")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def stats(errors: list[float]) -> str:
    e = np.array(errors) * 1000
    return f"{np.median(e):.1f} | {np.percentile(e, 90):.1f}" if e.size else "- | -"


PP_CLOSED = 0.95


def closures(events, phones: list[dict], duration: float) -> tuple[int, int]:
    """How many of the recording's p/b/m (the reference's phones) the mapped face closes for:
    PP >= PP_CLOSED at some ms of the phone's span, shifted by the mapper's lead."""
    from mimika.plugins.visemes.mapper import VisemeMapper

    mapper = VisemeMapper(VisemeMapper.Config(blink=False, gaze=False, head_motion=False, breathing=False))
    track = mapper.map(sorted(events, key=lambda e: e.start), duration)
    lead = mapper.config.lead
    hits = 0
    for phone in phones:
        times = np.arange(phone["b"], phone["b"] + phone["d"], 0.001) - lead
        hits += any(track.value("PP", float(t)) >= PP_CLOSED for t in times)
    return hits, len(phones)


def pyttsx3_row(english: list[str]) -> tuple[str, str, str, str]:
    """pyttsx3 (espeak driver) with timing: aligned against espeak's exact events."""
    try:
        from mimika.plugins.espeak.synth import EspeakSynthesizer
        from mimika.plugins.pyttsx3_tts.accuracy import boundary_errors
        from mimika.plugins.pyttsx3_tts.synth import Pyttsx3Synthesizer

        engine = Pyttsx3Synthesizer(Pyttsx3Synthesizer.Config(voice="en-us", rate=175, timing="aligned"))
    except Exception as exc:  # no platform engine here
        return ("pyttsx3 (espeak driver)", "timing: aligned phoneme boundaries", f"not run: {exc}", "")
    exact = EspeakSynthesizer(EspeakSynthesizer.Config(voice="en-us", rate=175))
    errors: list[float] = []
    for sentence in english:
        got = [e for e in engine.synthesize(sentence) if isinstance(e, Phoneme)]
        truth = [e for e in exact.synthesize(sentence) if isinstance(e, Phoneme)]
        errors += list(boundary_errors(got, truth))
    return (
        "pyttsx3 (espeak driver), rate 175",
        "timing: aligned phoneme boundaries",
        stats(errors),
        f"{len(english)} sentences",
    )


METHODS = {"auto": "PocketSphinx (auto)", "espeak": "espeak+DTW"}


def human_clips() -> list[tuple[Path, Path, list[dict]]]:
    """(audio, text, reference words) of each human clip and of the two joined (10.4 s)."""
    import wave

    clips = []
    for txt in sorted(SAMPLES.glob("austen-*.txt")):
        ref = [w for w in json.loads(txt.with_suffix(".json").read_text())["w"] if w["t"][0] not in "<(["]
        clips.append((txt.with_suffix(".wav"), txt, ref))
    folder = Path(tempfile.mkdtemp(prefix="bench-align-"))
    gap = np.zeros(int(0.3 * features.RATE), np.float32)
    parts, texts, joined_ref, offset = [], [], [], 0.0
    for wav, txt, ref in clips:
        samples, _ = load_audio(wav, features.RATE)
        parts += [gap, samples] if parts else [samples]
        texts.append(txt.read_text().strip() + ".")
        offset += gap.size / features.RATE if joined_ref else 0.0
        joined_ref += [{**w, "b": w["b"] + offset} for w in ref]
        offset += samples.size / features.RATE
    with wave.open(str(folder / "joined.wav"), "wb") as out:
        out.setnchannels(1), out.setsampwidth(2), out.setframerate(features.RATE)
        out.writeframes((np.concatenate(parts) * 32767).astype("<i2").tobytes())
    (folder / "joined.txt").write_text(" ".join(texts))
    return [*clips, (folder / "joined.wav", folder / "joined.txt", joined_ref)]


def cli_rows(runs: int) -> list[tuple[str, str, str, str]]:
    """`mimika align AUDIO --text-file TXT -o BASE` as a user runs it: wall time (median of
    `runs`, the process' start included) as x real time; every word placed; word starts
    against the reference (PocketSphinx's own alignment, which runs 8-19 ms early on speech
    whose truth is exact, so the espeak+DTW row is the independent one)."""
    import subprocess

    mimika = str(Path(sys.executable).with_name("mimika"))
    rows = []
    out = Path(tempfile.mkdtemp(prefix="bench-align-out-")) / "aligned"
    for wav, txt, ref in human_clips():
        seconds = load_audio(wav, features.RATE)[0].size / features.RATE
        for method, label in METHODS.items():
            walls = []
            for _ in range(runs):
                t0 = time.perf_counter()
                subprocess.run(
                    [mimika, "align", str(wav), "--text-file", str(txt), "--method", method, "-o", str(out)],
                    check=True,
                    capture_output=True,
                )
                walls.append(time.perf_counter() - t0)
            lines = out.with_suffix(".jsonl").read_text().splitlines()[1:]
            words = [e for e in map(json.loads, lines) if e["type"] == "word"]
            starts = [abs(w["start"] - r["b"]) for w, r in zip(words, ref, strict=False)]
            unsure = sum(w.get("confidence", 1.0) < 0.5 for w in words)
            where = f"human, {wav.stem} ({seconds:.1f} s)"
            wall = float(np.median(walls))
            samples, rate = load_audio(wav)
            text = parse_marked_text(txt.read_text().strip())
            method_name = "sphinx" if method == "auto" else method
            aligner.align(samples, rate, text, "en-us", method_name)  # decoders loaded
            inside = []
            for _ in range(runs):
                t0 = time.perf_counter()
                aligner.align(samples, rate, text, "en-us", method_name)
                inside.append(time.perf_counter() - t0)
            rows.append(
                (
                    where,
                    f"{label}: x real time, CLI wall (median of {runs}) | in-process",
                    f"{seconds / wall:.1f}x ({wall:.2f} s) | {seconds / np.median(inside):.1f}x",
                    "",
                )
            )
            rows.append(
                (
                    where,
                    f"{label}: word starts",
                    stats(starts),
                    f"{len(words)} of {len(ref)} words placed, {unsure} below confidence 0.5",
                )
            )
    return rows


def piper_rows() -> list[tuple[str, str, str, str]]:
    """Word starts on Piper speech (tests/speech.py's 20 sentences): a neural voice, not
    espeak's, whose word times are exact (its own durations): the independent truth."""
    import difflib

    sys.path.insert(0, str(ROOT / "tests"))
    from speech import SENTENCES

    try:
        from mimika.plugins.piper.synth import PiperSynthesizer

        synth = PiperSynthesizer(PiperSynthesizer.Config())
    except Exception as exc:  # the piper extra is not installed
        return [("Piper, 20 sentences", "word starts", f"not run: {exc}", "")]
    errors: dict[str, list[float]] = {m: [] for m in METHODS}
    for sentence in SENTENCES:
        text = parse_marked_text(sentence)
        items = list(synth.synthesize(text))
        audio = resample(
            np.concatenate([i.samples for i in items if hasattr(i, "samples")]),
            synth.sample_rate,
            features.RATE,
        )
        truth = [e for e in items if isinstance(e, Word)]
        for method in METHODS:
            method_name = "sphinx" if method == "auto" else method
            got = aligner.align(audio, features.RATE, text, "en-us", method_name, min_confidence=0.0)
            words = [e for e in got.events if isinstance(e, Word)]
            matcher = difflib.SequenceMatcher(
                a=[w.text.strip(".,?!").lower() for w in truth],
                b=[w.text.strip(".,?!").lower() for w in words],
                autojunk=False,
            )
            for m in matcher.get_matching_blocks():
                errors[method] += [abs(words[m.b + k].start - truth[m.a + k].start) for k in range(m.size)]
    return [
        (
            "Piper (en_US-joe-medium), 20 sentences",
            f"{label} word starts",
            stats(errors[m]),
            f"{len(errors[m])} words",
        )
        for m, label in METHODS.items()
    ]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="every 4th sentence")
    parser.add_argument(
        "--with-text", action="store_true", help="only alignment with text: the CLI's speed and word starts"
    )
    parser.add_argument("--runs", type=int, default=5, help="CLI runs per clip and method (median)")
    args = parser.parse_args()
    if args.with_text:
        print_table((cli_rows(args.runs) if SAMPLES.is_dir() else []) + piper_rows())
        return
    entries = yaml.safe_load(CORPUS.read_text())["sentences"]
    english = [e["text"] for e in entries if e.get("voice", "en-us") == "en-us"]
    ukrainian = [e["text"] for e in entries if e.get("voice") == "uk"]
    if args.quick:
        english, ukrainian = english[::4], ukrainian[::4]
    rows: list[tuple[str, str, str, str]] = []
    scores_match: list[float] = []
    scores_other: list[float] = []
    human_match: list[float] = []
    human_other: list[float] = []
    timers = {"dtw": Timer(), "sphinx": Timer(), "phones": Timer()}
    for name, condition in CONDITIONS.items():
        dtw_err: list[float] = []
        sphinx_err: list[float] = []
        sphinx_aligned = 0
        edits: list[float] = []
        for k, sentence in enumerate(english):
            text = parse_marked_text(sentence)
            voice, rate = "en-us" + VARIANTS[k % len(VARIANTS)], 130 + (k * 23) % 101
            truth = speak(text, voice, rate)
            x = resample(condition(truth.samples, truth.rate), truth.rate, features.RATE)
            seconds = x.size / features.RATE
            got = timers["dtw"].run(seconds, espeak_dtw.align_espeak, x, features.RATE, text, "en-us")
            dtw_err += boundary_errors(truth.events, got.events)
            scores_match.append(got.confidence)
            if name == "clean":
                other = parse_marked_text(english[(k + 7) % len(english)])
                scores_other.append(espeak_dtw.align_espeak(x, features.RATE, other, "en-us").confidence)
            sph = timers["sphinx"].run(seconds, aligner.align_sphinx, x, text, "en-us")
            if sph.confidence is not None:
                sphinx_aligned += 1
                sphinx_err += word_errors(truth.events, sph.events)
            rec = timers["phones"].run(seconds, aligner.recognize, x, "en-us")
            edits.append(normalized_edit_distance(viseme_seq(truth.events), viseme_seq(rec.events)))
        n = len(english)
        rows.append(
            (f"espeak English, {name}", "espeak+DTW phoneme boundaries", stats(dtw_err), f"{n} sentences")
        )
        rows.append(
            (
                f"espeak English, {name}",
                "PocketSphinx word boundaries",
                stats(sphinx_err),
                f"{sphinx_aligned} of {n} sentences aligned",
            )
        )
        rows.append(
            (
                f"espeak English, {name}",
                "no text: viseme edit distance",
                f"{np.mean(edits):.2f} (median {np.median(edits):.2f})",
                f"{n} sentences",
            )
        )
    uk_err: list[float] = []
    for k, sentence in enumerate(ukrainian):
        text = parse_marked_text(sentence)
        truth = speak(text, "uk" + VARIANTS[k % len(VARIANTS)], 130 + (k * 23) % 101)
        x = resample(truth.samples, truth.rate, features.RATE)
        got = timers["dtw"].run(x.size / features.RATE, espeak_dtw.align_espeak, x, features.RATE, text, "uk")
        uk_err += boundary_errors(truth.events, got.events)
        scores_match.append(got.confidence)
    rows.append(
        (
            "espeak Ukrainian, clean",
            "espeak+DTW phoneme boundaries",
            stats(uk_err),
            f"{len(ukrainian)} sentences",
        )
    )
    if SAMPLES.is_dir():
        human = {"espeak+DTW": [], "PocketSphinx": []}
        closed = {"espeak+DTW": [0, 0], "PocketSphinx": [0, 0]}
        recognized: list[float] = []
        unheard_starts: list[float] = []
        said_words = 0
        for txt in sorted(SAMPLES.glob("austen-*.txt")):
            samples, rate = load_audio(txt.with_suffix(".wav"), features.RATE)
            said = parse_marked_text(txt.read_text().strip())
            ref = [w for w in json.loads(txt.with_suffix(".json").read_text())["w"] if w["t"][0] not in "<(["]
            edges = np.array([t for w in ref for t in (w["b"], w["b"] + w["d"])])
            got = espeak_dtw.align_espeak(samples, rate, said, "en-us")
            human_match.append(got.confidence)
            human["espeak+DTW"] += list(np.abs(word_edges(got.events) - edges))
            sph = aligner.align_sphinx(samples, said, "en-us")
            human["PocketSphinx"] += list(np.abs(word_edges(sph.events) - edges))
            words = json.loads(txt.with_name(txt.stem + ".phone.json").read_text())["w"]
            bilabials = [p for w in words for p in w.get("w", []) if p["t"] in ("P", "B", "M")]
            said_phones = [
                Phoneme(p["b"], p["b"] + p["d"], p["t"], "arpabet") for w in words for p in w.get("w", [])
            ]
            heard = aligner.recognize(resample(samples, rate, features.RATE), "en-us")
            recognized.append(normalized_edit_distance(viseme_seq(said_phones), viseme_seq(heard.events)))
            reference = [Word(w["b"], w["b"] + w["d"], w["t"].split("(")[0]) for w in ref]
            unheard_starts += word_errors(reference, heard.events)[::2]  # starts (pairs: start, end)
            said_words += len(reference)
            for method, found in (("espeak+DTW", got), ("PocketSphinx", sph)):
                hits, total = closures(found.events, bilabials, samples.size / rate)
                closed[method][0] += hits
                closed[method][1] += total
            for other in english[:: max(1, len(english) // 8)]:
                human_other.append(
                    espeak_dtw.align_espeak(samples, rate, parse_marked_text(other), "en-us").confidence
                )
        for method, errors in human.items():
            rows.append(
                (
                    "human (LibriVox, 2 clips)",
                    f"{method} word boundaries",
                    stats(errors),
                    f"{len(errors)} boundaries",
                )
            )
            hits, total = closed[method]
            rows.append(
                (
                    "human (LibriVox, 2 clips)",
                    f"{method}: p/b/m closed (PP >= {PP_CLOSED})",
                    f"{hits}/{total}",
                    "",
                )
            )
        if recognized:
            rows.append(
                (
                    "human (LibriVox, 2 clips)",
                    "no text: viseme edit distance",
                    f"{np.mean(recognized):.2f}",
                    "",
                )
            )
            rows.append(
                (
                    "human (LibriVox, 2 clips)",
                    "no text: word starts (words heard and said)",
                    stats(unheard_starts),
                    f"{len(unheard_starts)} of {said_words} words",
                )
            )
    rows.append(pyttsx3_row(english))
    if SAMPLES.is_dir():
        rows += cli_rows(args.runs)
    rows += piper_rows()
    print_table(rows)
    print(
        f"\nespeak+DTW confidence (threshold {aligner.MIN_CONFIDENCE}): espeak speech, matching text "
        f"min {min(scores_match):.3f}, another sentence's text max {max(scores_other):.3f} "
        f"({sum(c >= aligner.MIN_CONFIDENCE for c in scores_other)}/{len(scores_other)} accepted)"
    )
    if human_match:
        print(
            f"human speech, matching text min {min(human_match):.3f}, another sentence's text max "
            f"{max(human_other):.3f} ({sum(c >= aligner.MIN_CONFIDENCE for c in human_other)}/{len(human_other)} accepted)"
        )
    print(
        f"speed (x real time, wall clock and CPU time): espeak+DTW {timers['dtw'].speed()}, "
        f"PocketSphinx with text {timers['sphinx'].speed()}, phones without text {timers['phones'].speed()}"
    )


if __name__ == "__main__":
    main()
