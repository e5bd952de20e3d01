"""The offline driver and the record -> replay path, through the real command line."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from mimika.pipeline.audio import read_wav
from mimika.pipeline.runner import build_pipeline, run_offline
from mimika.pipeline.text import parse_marked_text


def run(profile: str, text: str, tmp_path, *overrides: str):
    pipeline = build_pipeline(profile, [f"audio.path={tmp_path / 'out.wav'}", *overrides], base_dir=tmp_path)
    try:
        result = run_offline(pipeline, parse_marked_text(text))
    finally:
        pipeline.close()
    return result, pipeline.renderer.stats, read_wav(tmp_path / "out.wav")


def test_frames_cover_the_audio_at_frame_times(tmp_path):
    result, stats, (samples, rate) = run("tone", "Hello [joy] world", tmp_path)
    assert rate == 16000 and abs(len(samples) / rate - result.duration) < 1e-9
    assert stats.frames == int(np.ceil(result.duration * 25))
    assert stats.first_time == 0.0 and abs(stats.last_time - (stats.frames - 1) / 25) < 1e-12
    assert [e.name for e in result.events if hasattr(e, "intensity")] == ["joy"]


def test_the_same_input_gives_identical_frames_and_audio(tmp_path):
    first = run("tone", "Say it twice [joy 40%] please", tmp_path)
    second = run("tone", "Say it twice [joy 40%] please", tmp_path)
    assert first[1].digest == second[1].digest and first[1].frames == second[1].frames
    assert np.array_equal(first[2][0], second[2][0])
    different = run("tone", "Say it once [joy 40%] please", tmp_path)
    assert different[1].digest != first[1].digest


def test_record_then_render_transcript_replays_deterministically(tmp_path, mimika):
    recorded = mimika(
        "record", "Hello [joy 60%] there friend", "-o", "hello", "--profile", "tone", cwd=tmp_path
    )
    assert recorded.returncode == 0, recorded.stderr
    assert (tmp_path / "hello.jsonl").is_file() and (tmp_path / "hello.wav").is_file()
    digests = []
    for attempt in range(2):
        wav = tmp_path / f"replayed{attempt}.wav"
        result = mimika("render", "--transcript", "hello.jsonl", "--profile", "tone", "--set", f"audio.path={wav}",
                        cwd=tmp_path)  # fmt: skip
        assert result.returncode == 0, result.stderr
        digests.append(read_wav(wav)[0])
    original, _ = read_wav(tmp_path / "hello.wav")
    assert np.array_equal(digests[0], original) and np.array_equal(digests[1], original)

    direct = run("tone", "Hello [joy 60%] there friend", tmp_path)
    replay = run(
        "tone", "", tmp_path, "synthesizer.use=replay", f"synthesizer.transcript={tmp_path / 'hello.jsonl'}"
    )
    assert replay[0].events == direct[0].events
    assert replay[1].digest == direct[1].digest


def test_user_mistakes_end_in_one_line(tmp_path, mimika):
    cases = [
        (["render", "Hi [jy]", "--profile", "tone"], "text: column 5: unknown emotion 'jy'"),
        (["render", "--transcript", "missing.jsonl", "--profile", "tone"], "missing.jsonl does not exist"),
        (["render", "hi", "-o", "x.mp4", "--profile", "tone"], "renderer 'null' writes no file"),
        (["record", "hi", "-o", "nowhere/x", "--profile", "tone"], "folder nowhere does not exist"),
        (["render", "--text-file", "bad.txt", "--profile", "tone"], "bad.txt: not UTF-8 text"),
    ]
    (tmp_path / "bad.txt").write_bytes(b"caf\xe9")
    for args, message in cases:
        result = mimika(*args, cwd=tmp_path)
        assert result.returncode == 2, (args, result.stderr)
        assert message in result.stderr and result.stderr.count("\n") == 1, result.stderr


BLAS_THREADS_AFTER_BUILD = """
from threadpoolctl import threadpool_info
from mimika.pipeline.runner import build_pipeline
build_pipeline("tone").close()
print(",".join(str(pool["num_threads"]) for pool in threadpool_info() if pool["user_api"] == "blas"))
"""


def test_a_pipeline_runs_on_one_blas_thread_unless_the_user_chose(tmp_path):
    """OpenBLAS's idle threads spin between the small products of every frame (pipeline/blas.py):
    a built pipeline leaves one, and a number the user set in the environment stands."""

    def threads(**env: str) -> str:
        clean = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
        command = [sys.executable, "-c", BLAS_THREADS_AFTER_BUILD]
        done = subprocess.run(
            command, env={**clean, **env}, capture_output=True, text=True, timeout=25, cwd=tmp_path
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    assert threads() == "1"
    assert threads(OPENBLAS_NUM_THREADS="2") == "2"
