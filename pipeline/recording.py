"""A recording is a pair, BASE.wav and BASE.jsonl, written together.

A WAV replaced beside an older transcript replays as if it belonged to it (the face
moves to the old words over the new speech), so `write_recording` renames neither
file until both are complete. The replay synthesizer checks the pair on read (the
header's duration against the WAV's).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .audio import write_wav
from .errors import ConfigError, MimikaError
from .events import AudioChunk
from .files import atomic_output
from .transcript import Transcript, write_transcript


def write_recording(
    wav_path: Path, jsonl_path: Path, chunks: Sequence[AudioChunk], transcript: Transcript
) -> None:
    """Both files under temporary names first, then both renamed: a failed write (a full disk)
    leaves the earlier pair as it was, and is one line naming the file, not a traceback."""
    for path in (wav_path, jsonl_path):
        if path.is_dir():  # a rename over a folder fails only after the other file was renamed
            raise ConfigError(f"-o: cannot write '{path}': it is a folder")
    writing = wav_path
    try:
        with atomic_output(wav_path) as wav_tmp, atomic_output(jsonl_path) as jsonl_tmp:
            write_wav(wav_tmp, chunks, transcript.sample_rate)
            writing = jsonl_path
            write_transcript(transcript, jsonl_tmp, audio_name=wav_path.name)
    except OSError as exc:
        raise MimikaError(
            f"cannot write '{writing}': {exc.strerror or exc}; "
            f"'{wav_path.name}' and '{jsonl_path.name}' were left as they were"
        ) from None
