"""mimika align: decoding any recording, espeak+DTW and PocketSphinx alignment, phone
recognition, and every refusal (one line, exit 2, nothing written)."""

from __future__ import annotations

import difflib
import importlib.util
import itertools
import json
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest
from ci import missing

from mimika.pipeline.audio import write_wav
from mimika.pipeline.events import Emotion, Phoneme, Word
from mimika.pipeline.text import parse_marked_text
from mimika.pipeline.transcript import read_transcript
from mimika.plugins.align import aligner, espeak_dtw, features, sphinx
from mimika.plugins.align.decode import load_audio, resample
from mimika.plugins.align.reference import speak

SAMPLES = Path(__file__).resolve().parent.parent.parent / "shared" / "speech-samples"
SENTENCE = "My mother made marmalade every Monday morning."


def encode(path: Path, samples: np.ndarray, rate: int, codec: str, fmt: str, channels: int = 1) -> Path:
    """Write `samples` with PyAV's encoder (`codec` in sample format `fmt`), `channels` copies."""
    layout = "mono" if channels == 1 else "stereo"
    with av.open(str(path), "w") as out:
        stream = out.add_stream(codec, rate=rate, layout=layout)
        stream.format = fmt
        planar = av.AudioFormat(fmt).is_planar
        data = np.tile(samples, (channels, 1)) if planar else np.repeat(samples, channels)[None, :]
        kind = {"s16": np.int16, "s16p": np.int16, "s32": np.int32, "s32p": np.int32}.get(
            fmt.rstrip("p"), np.float32
        )
        if kind is np.int16:
            data = (data * 32767).astype(np.int16)
        elif kind is np.int32:
            data = (data * 2**31 * 0.999).astype(np.int32)
        else:
            data = data.astype(np.float32)
        size = stream.codec_context.frame_size or 1024
        step = size * (1 if planar else channels)
        for i, start in enumerate(range(0, data.shape[1], step)):
            frame = av.AudioFrame.from_ndarray(
                np.ascontiguousarray(data[:, start : start + step]), format=fmt, layout=layout
            )
            frame.sample_rate = rate
            frame.pts = i * size
            frame.time_base = Fraction(1, rate)
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)
    return path


@pytest.fixture(scope="module")
def spoken():
    """A sentence spoken by another voice, at another rate, than the aligner's reference."""
    text = parse_marked_text(SENTENCE)
    return text, speak(text, "en-us+f2", 140)


@pytest.mark.parametrize(
    ("name", "codec", "fmt", "channels", "rate"),
    [
        ("s16-44k-stereo.wav", "pcm_s16le", "s16", 2, 44100),
        ("s24-48k.wav", "pcm_s24le", "s32", 1, 48000),
        ("float-8k.wav", "pcm_f32le", "flt", 1, 8000),
        ("x.flac", "flac", "s16", 2, 22050),
        ("x.mp3", "libmp3lame", "s16p", 2, 44100),
        ("opus.ogg", "libopus", "flt", 2, 48000),
    ],
)
def test_any_common_format_decodes_to_the_same_signal(tmp_path, name, codec, fmt, channels, rate):
    t = np.arange(rate) / rate
    tone = (0.5 * np.sin(2 * np.pi * 300 * t) * np.minimum(1, 4 * t)).astype(np.float32)
    path = encode(tmp_path / name, tone, rate, codec, fmt, channels)
    samples, got_rate = load_audio(path, 16000)
    assert got_rate == 16000
    assert abs(samples.size - 16000) < 1200  # codec priming and padding
    middle = samples[4000:12000]
    assert abs(np.sqrt(np.mean(middle**2)) - 0.5 / np.sqrt(2)) < 0.05  # level kept, channels averaged
    spectrum = np.abs(np.fft.rfft(middle))
    assert abs(np.argmax(spectrum) * 16000 / middle.size - 300) < 4
    if not name.endswith((".mp3", ".ogg")):  # lossless: the very samples
        expected = resample(tone, rate, 16000)
        assert np.max(np.abs(samples[: expected.size] - expected)) < 2e-3


def phoneme_errors(truth, got) -> np.ndarray:
    a = np.array([e.start for e in truth if isinstance(e, Phoneme)][1:])
    b = np.array([e.start for e in got if isinstance(e, Phoneme)][1:])
    assert a.size == b.size
    return np.abs(a - b) * 1000


def test_espeak_dtw_aligns_a_synthesized_sentence(spoken):
    text, truth = spoken
    x = resample(truth.samples, truth.rate, features.RATE)
    got = espeak_dtw.align_espeak(x, features.RATE, text, "en-us")
    errors = phoneme_errors(truth.events, got.events)
    assert np.median(errors) <= 15 and np.percentile(errors, 90) <= 40
    assert got.confidence >= aligner.MIN_CONFIDENCE


def test_espeak_dtw_aligns_ukrainian():
    text = parse_marked_text("Мій брат переніс п'ять великих коробок.")
    truth = speak(text, "uk+m3", 200)
    got = espeak_dtw.align_espeak(truth.samples, truth.rate, text, "uk")
    errors = phoneme_errors(truth.events, got.events)
    assert np.median(errors) <= 25


def test_pocketsphinx_aligns_words_and_places_emotions(spoken):
    _, truth = spoken
    marked = parse_marked_text("My mother made [joy] marmalade every Monday morning.")
    x = resample(truth.samples, truth.rate, features.RATE)
    got = aligner.align(x, features.RATE, marked, "en-us")
    assert got.method == "pocketsphinx" and got.timing == "aligned"
    words = [e for e in got.events if isinstance(e, Word)]
    truth_words = [e for e in truth.events if isinstance(e, Word)]
    assert [w.text for w in words] == [w.text for w in truth_words]
    errors = np.abs(np.array([w.start for w in words]) - np.array([w.start for w in truth_words])) * 1000
    assert np.median(errors) <= 40
    (emotion,) = [e for e in got.events if isinstance(e, Emotion)]
    assert emotion.name == "joy" and emotion.start == next(w.start for w in words if w.text == "marmalade")
    assert marked.source[words[3].char_start : words[3].char_end] == "marmalade"


def test_without_text_the_words_are_recognized_then_aligned(spoken):
    _, truth = spoken
    if importlib.util.find_spec("faster_whisper") is None:
        missing("no recognizer is installed: pip install -e '.[whisper]'")
    x = resample(truth.samples, truth.rate, features.RATE)
    got = aligner.align(x, features.RATE, None, "en-us")
    assert got.timing == "recognized" and got.method.startswith("whisper + ")
    heard = got.words.lower().strip(".").split()
    said = SENTENCE.lower().strip(".").split()
    matched = sum(block.size for block in difflib.SequenceMatcher(None, said, heard).get_matching_blocks())
    assert matched >= len(said) - 1, got.words  # tiny.en hears "marmalade" as "more of a late"
    words = [e for e in got.events if isinstance(e, Word)]
    assert [w.text.lower() for w in words] == [w.strip(".,").lower() for w in got.words.split()]
    truth_words = [e for e in truth.events if isinstance(e, Word)]
    starts = {w.text.lower(): w.start for w in truth_words}
    errors = [abs(w.start - starts[w.text.lower()]) * 1000 for w in words if w.text.lower() in starts]
    assert len(errors) >= len(said) - 1 and np.median(errors) <= 40


def test_phone_recognition_without_text(spoken):
    _, truth = spoken
    x = resample(truth.samples, truth.rate, features.RATE)
    got = aligner.recognize_phones(x, "en-us")
    phones = [e for e in got.events if isinstance(e, Phoneme)]
    assert got.timing == "recognized" and phones[0].alphabet == "arpabet"
    labels = {p.symbol for p in phones}
    assert {"M", "D"} <= labels  # the sentence's m's and d's are heard
    assert phones[-1].end <= x.size / features.RATE + 0.02


def test_unknown_words_are_pronounced_by_espeak():
    text = parse_marked_text("Zorblax paid 42 dollars.")
    truth = speak(text, "en-us", 170)
    x = resample(truth.samples, truth.rate, features.RATE)
    got = aligner.align(x, features.RATE, text, "en-us")
    assert [w.text for w in got.events if isinstance(w, Word)] == ["Zorblax", "paid", "42", "dollars"]


@pytest.mark.parametrize("method", ["sphinx", "espeak"])
def test_human_clip_word_boundaries(method):
    if not SAMPLES.is_dir():
        missing(f"{SAMPLES} is not here")
    txt = SAMPLES / "austen-0880.txt"
    samples, rate = load_audio(txt.with_suffix(".wav"))
    ref = [w for w in json.loads(txt.with_suffix(".json").read_text())["w"] if w["t"][0] not in "<(["]
    got = aligner.align(samples, rate, parse_marked_text(txt.read_text().strip()), "en-us", method)
    words = [e for e in got.events if isinstance(e, Word)]
    errors = [abs(w.start - r["b"]) for w, r in zip(words, ref, strict=True)]
    errors += [abs(w.end - r["b"] - r["d"]) for w, r in zip(words, ref, strict=True)]
    assert np.median(errors) * 1000 <= (30 if method == "sphinx" else 50)


def test_a_word_that_opens_with_a_stop_starts_at_its_closure():
    """espeak's event for a stop is its release; the word begins with the silent closure."""
    ref = speak(parse_marked_text("Say to Kate today. Bob came."), "en-us", 175)
    before = {w.text: w.start for w in ref.events if isinstance(w, Word)}
    after = {w.text: w.start for w in espeak_dtw.words_start_at_closures(ref) if isinstance(w, Word)}
    assert after["Say"] == before["Say"]  # a fricative has no closure
    assert after["Bob"] == before["Bob"]  # the silence before it is a pause, not a closure
    for word in ("to", "Kate", "today"):
        assert 0.01 <= before[word] - after[word] <= espeak_dtw.MAX_CLOSURE_SECONDS, word
        at = int(after[word] * ref.rate)
        gap = ref.samples[at : int(before[word] * ref.rate) - ref.rate // 200]
        assert np.abs(gap).max() < 0.01 * np.abs(ref.samples).max()  # the closure is silent


def test_espeak_dtw_places_every_word_with_a_confidence(spoken):
    text, truth = spoken
    x = resample(truth.samples, truth.rate, features.RATE)
    words = [
        e for e in espeak_dtw.align_espeak(x, features.RATE, text, "en-us").events if isinstance(e, Word)
    ]
    assert [w.text for w in words] == [w.text for w in truth.events if isinstance(w, Word)]
    assert all(w.confidence is not None and w.confidence >= 0.9 for w in words)
    squeezed = espeak_dtw.word_confidence(Word(0.0, 0.4, "said"), Word(1.0, 1.02, "said"))
    assert squeezed < 0.25 and espeak_dtw.word_confidence(Word(0, 0.4, "a"), Word(1, 1.1, "a")) == 1.0


def test_a_word_pocketsphinx_could_not_be_given_is_still_placed():
    """A word with no pronunciation is not in PocketSphinx's text; the events keep it, in
    its place, with confidence 0, and the words after it keep their own texts."""
    seg = sphinx.Segment
    found = sphinx.SphinxResult(
        words=(
            (seg(0.0, 0.3, "one"), (seg(0.0, 0.3, "W"),)),
            (seg(0.3, 0.6, "three"), (seg(0.3, 0.6, "TH"),)),
        ),
        score=0.0,
        spoken=(0, 2),
    )
    text = parse_marked_text("one ___ three")
    spans = [(0, 3), (4, 7), (8, 13)]
    words = [e for e in aligner.sphinx_events(found, text, spans, 0.6) if isinstance(e, Word)]
    assert [(w.text, w.start, w.end, w.confidence) for w in words] == [
        ("one", 0.0, 0.3, None),
        ("___", 0.3, 0.3, 0.0),
        ("three", 0.3, 0.6, None),
    ]


# -- the command ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sentence_mp3(tmp_path_factory, spoken):
    _, truth = spoken
    path = tmp_path_factory.mktemp("align") / "said.mp3"
    lead = np.zeros(int(0.4 * truth.rate), np.float32)  # 0.4 s of silence before the words
    return encode(path, np.concatenate([lead, truth.samples]), truth.rate, "libmp3lame", "s16p", 1)


def test_align_command_writes_a_transcript_render_can_replay(mimika, tmp_path, sentence_mp3):
    result = mimika(
        "align", str(sentence_mp3), "--text", "[joy 60%] " + SENTENCE, "-o", str(tmp_path / "out")
    )
    assert result.returncode == 0, result.stderr
    transcript = read_transcript(tmp_path / "out.jsonl")
    assert transcript.timing == "aligned" and transcript.audio_path == tmp_path / "out.wav"
    assert (tmp_path / "out.wav").is_file()
    emotion = next(e for e in transcript.events if isinstance(e, Emotion))
    first = next(e for e in transcript.events if isinstance(e, Word))
    assert (emotion.name, emotion.intensity, emotion.start) == (
        "joy",
        0.6,
        first.start,
    ) and abs(first.start - 0.4) < 0.04
    replay = mimika("render", "--transcript", str(tmp_path / "out.jsonl"), "--set", "renderer.use=null")
    assert replay.returncode == 0, replay.stderr


def test_align_command_uses_espeak_dtw_for_other_languages(mimika, tmp_path):
    text = "Доброго ранку всім."
    truth = speak(parse_marked_text(text), "uk+f2", 180)
    write_wav(tmp_path / "uk.wav", truth.samples, truth.rate)
    result = mimika(
        "align", str(tmp_path / "uk.wav"), "--text", text, "--language", "uk", "-o", str(tmp_path / "uk")
    )
    assert result.returncode == 0, result.stderr
    assert "espeak+dtw" in result.stdout
    assert read_transcript(tmp_path / "uk.jsonl").audio_path == tmp_path / "uk.wav"


def refused(result, tmp_path, *words: str) -> None:
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mimika: error:"), result.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert not list(tmp_path.glob("out*")) and not list(tmp_path.glob(".out*"))


def test_silence_only_is_refused(mimika, tmp_path):
    write_wav(tmp_path / "quiet.wav", np.zeros(16000, np.float32), 16000)
    refused(mimika("align", str(tmp_path / "quiet.wav"), "-o", str(tmp_path / "out")), tmp_path, "silence")


def test_a_file_that_is_not_audio_is_refused(mimika, tmp_path):
    (tmp_path / "notes.wav").write_text("these are not samples\n" * 50)
    refused(
        mimika("align", str(tmp_path / "notes.wav"), "-o", str(tmp_path / "out")),
        tmp_path,
        "notes.wav",
        "not an audio file",
    )


def test_text_that_does_not_match_is_refused(mimika, tmp_path, sentence_mp3):
    for language in ("en-us", "uk"):
        other = (
            "Please send the annual report to the office by Friday."
            if language == "en-us"
            else "Доброго ранку всім."
        )
        result = mimika(
            "align", str(sentence_mp3), "--text", other, "--language", language, "-o", str(tmp_path / "out")
        )
        refused(result, tmp_path, "does not match", "confidence")


@pytest.mark.parametrize("text", ["", "   ", "[joy]"])
def test_empty_text_is_refused(mimika, tmp_path, sentence_mp3, text):
    refused(
        mimika("align", str(sentence_mp3), "--text", text, "-o", str(tmp_path / "out")), tmp_path, "empty"
    )


def test_audio_over_the_media_limit_is_refused(mimika, tmp_path, sentence_mp3):
    result = mimika(
        "align", str(sentence_mp3), "-o", str(tmp_path / "out"), env={"MIMIKA_MAX_MEDIA_SECONDS": "1"}
    )
    refused(result, tmp_path, "media limit", "MIMIKA_MAX_MEDIA_SECONDS")


def test_recording_synthesizer_streams_the_recording_with_aligned_events(tmp_path, spoken):
    from mimika.plugins.align.recording import RecordingSynthesizer

    _text, truth = spoken
    write_wav(tmp_path / "said.wav", truth.samples, truth.rate)
    synth = RecordingSynthesizer(RecordingSynthesizer.Config(path=str(tmp_path / "said.wav"), text=SENTENCE))
    items = list(synth.synthesize(parse_marked_text("")))  # no text given: the profile's text
    chunks = [i for i in items if hasattr(i, "samples")]
    assert sum(c.samples.size for c in chunks) == truth.samples.size
    assert chunks[0].start_sample == 0 and all(
        a.end_sample == b.start_sample for a, b in itertools.pairwise(chunks)
    )
    words = [i for i in items if isinstance(i, Word)]
    assert [w.text for w in words] == [w.text for w in truth.events if isinstance(w, Word)]


def test_render_speaks_a_recording_in_one_step(mimika, tmp_path, spoken):
    _, truth = spoken
    write_wav(tmp_path / "said.wav", truth.samples, truth.rate)
    sets = ["synthesizer.use=recording", f"synthesizer.path={tmp_path / 'said.wav'}", "renderer.use=null"]
    result = mimika("render", "[joy] " + SENTENCE, *[a for s in sets for a in ("--set", s)])
    assert result.returncode == 0, result.stderr
    assert f"{truth.samples.size / truth.rate:.2f} s" in result.stdout + result.stderr


@pytest.mark.timeout(120)  # 9 s on a quiet machine; over 30 s with its cores shared three ways
def test_a_recording_pocketsphinx_cannot_align_falls_back_to_espeak_dtw():
    """PocketSphinx finds no path through two minutes in one piece; espeak+DTW times it."""
    import yaml

    corpus = Path(__file__).resolve().parent.parent / "tools" / "lipsync_corpus.yaml"
    sentences = [e["text"] for e in yaml.safe_load(corpus.read_text())["sentences"] if "voice" not in e]
    text = parse_marked_text(" ".join(sentences))
    truth = speak(text, "en-us+m3", 180)
    x = resample(truth.samples, truth.rate, features.RATE)
    assert x.size / features.RATE > 100
    got = aligner.align(x, features.RATE, text, "en-us")
    assert got.method == "espeak+dtw" and "PocketSphinx found no alignment" in got.note
    assert np.median(phoneme_errors(truth.events, got.events)) <= 15
