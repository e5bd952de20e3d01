"""tools/fuzz.py in CI: a short budget over every reader, and the harness's own failure detection."""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
import warnings
from pathlib import Path

import budgets
import numpy as np
import pytest

from mimika.pipeline.audio import read_wav

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

import fuzz  # noqa: E402

pytestmark = budgets.BUILD

SECONDS = float(os.environ.get("MIMIKA_FUZZ_SECONDS", "35"))
SEED = os.environ.get("MIMIKA_FUZZ_SEED", "12")
"""Fixed, so a CI failure can be rerun; set MIMIKA_FUZZ_SEED to explore others."""


@pytest.fixture(scope="module")
def pool():
    workers = fuzz.Pool(memory_cap=256 * fuzz.MIB)
    yield workers
    workers.stop()


def test_a_short_fuzz_run_finds_no_traceback_timeout_or_memory_blowup(tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "fuzz.py"), "--seconds", str(SECONDS), "--cases", "100000",
         "--seed", SEED, "--timeout", "30", "--out", str(tmp_path / "failures")],
        capture_output=True, text=True, timeout=SECONDS + 300, cwd=tmp_path,
    )  # fmt: skip
    summary = re.search(r"fuzz: (\d+) cases .*?(\d+) tracebacks, (\d+) timeouts, (\d+) memory", result.stdout)
    assert summary, result.stdout[-3000:] + result.stderr[-3000:]
    cases, tracebacks, timeouts, memory = map(int, summary.groups())
    saved = sorted(p.name for p in (tmp_path / "failures").glob("*.why.txt"))
    assert result.returncode == 0, result.stdout[-4000:]
    assert (tracebacks, timeouts, memory, saved) == (0, 0, 0, [])
    assert cases >= 100  # every target had its turn (the summary has a line for each)
    for target in fuzz.targets():
        assert re.search(rf"^{re.escape(target)}\s+[1-9]", result.stdout, re.M), target


@pytest.mark.parametrize(
    ("target", "payload", "kind"),
    [
        ("selftest:hang", None, "timeout"),
        ("selftest:allocate", 512 * fuzz.MIB, "memory"),  # over the pool's 256 MiB of address space
        ("selftest:other", None, "traceback"),
        ("text", "fine [joy] text", "accepted"),
        ("text", "[jy] unknown emotion", "clean"),
        ("message", '{"type": "ping"}', "accepted"),
    ],
)
def test_the_harness_tells_failures_from_clean_cases(pool, target, payload, kind):
    outcome = pool.run(target, payload, timeout=3.0)
    assert outcome.kind == kind, outcome.detail


def test_peak_rss_is_measured_per_case(pool):
    big, small = pool.run("selftest:grow", 96 * fuzz.MIB, 30.0), pool.run("selftest:grow", 1, 30.0)
    assert big.kind == small.kind == "accepted"
    assert big.growth >= 90 * fuzz.MIB > 10 * fuzz.MIB >= small.growth  # the peak was reset between cases


def test_a_failure_is_saved_with_its_input(tmp_path):
    outcome = fuzz.Outcome("traceback", "Traceback ...\nKeyError: 'x'")
    stem = fuzz.save_failure(tmp_path, 1, "transcript:polly", b"\x00\xff", outcome)
    assert stem.with_suffix(".bin").read_bytes() == b"\x00\xff"
    assert "KeyError" in Path(f"{stem}.why.txt").read_text()


# --- what the fuzzer found, kept fixed ---------------------------------------------------------


def test_a_float64_wav_beyond_float32_reads_as_full_scale_without_a_warning(tmp_path):
    samples = np.array([1e300, -1e300, 0.5, np.nan], "<f8").tobytes()
    fmt = struct.pack("<HHIIHH", 3, 1, 16000, 16000 * 8, 8, 64)
    body = (
        b"WAVE"
        + b"fmt "
        + struct.pack("<I", len(fmt))
        + fmt
        + b"data"
        + struct.pack("<I", len(samples))
        + samples
    )
    path = tmp_path / "loud.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        data, rate = read_wav(path)
    assert rate == 16000 and data.tolist() == [1.0, -1.0, 0.5, 0.0]
