"""`mimika record` writes its WAV and JSONL as one pair, and replay refuses a pair that is not one.

The failed write is real: the child runs under RLIMIT_FSIZE, so the kernel answers the
transcript's write with EFBIG exactly as a full disk answers with ENOSPC, after the
(smaller) WAV has been written in full.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mimika.pipeline.audio import write_wav

LIMIT_BYTES = 64 * 1024
"""Larger than the WAV of one 0.25 s tone word (8 kB), smaller than its transcript."""


@pytest.fixture
def small_disk(tmp_path):
    """A 64 kB tmpfs: a real full disk (ENOSPC). Mounting needs root (or CAP_SYS_ADMIN)."""
    folder = tmp_path / "disk"
    folder.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()[:200]}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def record(tmp_path: Path, text: str, limit: int | None = None) -> subprocess.CompletedProcess:
    def cap_file_size() -> None:
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.run(
        [sys.executable, "-m", "mimika.pipeline", "record", text, "-o", "take", "--profile", "tone"],
        cwd=tmp_path,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=cap_file_size,
    )


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_failed_transcript_write_leaves_the_old_pair(tmp_path):
    first = record(tmp_path, "Hello [joy] there")
    assert first.returncode == 0, first.stderr
    before = snapshot(tmp_path)
    assert set(before) == {"take.wav", "take.jsonl"}

    # One word of 3000 letters: 0.25 s of audio (8 kB of WAV), 3000 phonemes (~200 kB of JSONL).
    failed = record(tmp_path, "a" * 3000, limit=LIMIT_BYTES)
    assert failed.returncode == 1, failed.stderr
    assert "Traceback" not in failed.stderr
    error = failed.stderr.strip().splitlines()[-1]
    assert error.startswith("mimika: error: cannot write 'take.jsonl'"), failed.stderr
    assert "File too large" in error and "left as they were" in error
    assert snapshot(tmp_path) == before  # the old pair, byte for byte, and no temporary file

    again = record(tmp_path, "a" * 3000)  # without the cap the same take is written whole
    assert again.returncode == 0, again.stderr
    assert snapshot(tmp_path).keys() == before.keys() and snapshot(tmp_path) != before


def test_a_full_disk_at_the_transcript_leaves_the_old_pair(small_disk):
    assert record(small_disk, "Hello [joy] there").returncode == 0
    before = snapshot(small_disk)
    failed = record(small_disk, "a" * 3000)  # its 8 kB WAV fits, its ~200 kB transcript does not
    assert failed.returncode == 1 and "Traceback" not in failed.stderr, failed.stderr
    assert "No space left on device" in failed.stderr.strip().splitlines()[-1]
    assert snapshot(small_disk) == before


def test_a_folder_in_the_way_changes_neither_file(tmp_path):
    (tmp_path / "take.jsonl").mkdir()
    result = record(tmp_path, "Hello there")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "take.jsonl" in result.stderr and "folder" in result.stderr
    assert not (tmp_path / "take.wav").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["take.jsonl"]


def test_replay_refuses_a_wav_that_is_not_the_recorded_one(tmp_path, mimika):
    assert record(tmp_path, "Hello [joy] there").returncode == 0
    rate = 16000
    write_wav(tmp_path / "take.wav", np.zeros(round(7.86 * rate), np.float32), rate)
    result = mimika("render", "--transcript", "take.jsonl", "--profile", "tone", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    error = result.stderr.strip().splitlines()[-1]
    assert "7.86" in error and "0.50" in error, error
