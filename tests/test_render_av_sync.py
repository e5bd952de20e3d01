"""tools/av_sync.py recovers a known offset between the sound and the mouth in a real MP4."""

from __future__ import annotations

import dataclasses
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mimika.pipeline.scene import AudioTrack, Scene
from mimika.plugins.gl.camera import CameraConfig
from mimika.plugins.gl.shapes import head_with_mouth_mesh, head_with_mouth_topology
from mimika.plugins.gl.video import VideoRenderer

ROOT = Path(__file__).resolve().parent.parent
FPS = 25.0
RATE = 16000
SECONDS = 4.0


def load_av_sync():
    spec = importlib.util.spec_from_file_location("av_sync", ROOT / "tools" / "av_sync.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["av_sync"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def syllables(seconds: float, seed: int = 3) -> np.ndarray:
    """An amplitude envelope 0..1 at RATE: bursts of random length and spacing, like speech."""
    rng = np.random.default_rng(seed)
    env = np.zeros(int(seconds * RATE))
    t = 0.2
    while t < seconds - 0.4:
        length = rng.uniform(0.08, 0.3)
        a, b = int(t * RATE), int((t + length) * RATE)
        env[a:b] = np.hanning(b - a) ** 0.5
        t += length + rng.uniform(0.05, 0.35)
    return env


def make_video(path: Path, picture_delay_s: float, cavity: tuple[float, float, float] | None = None) -> None:
    env = syllables(SECONDS)
    t = np.arange(len(env)) / RATE
    audio = (0.4 * env * np.sin(2 * np.pi * 180 * t)).astype(np.float32)
    frames = int(SECONDS * FPS)
    renderer = VideoRenderer(
        VideoRenderer.Config(
            path=path, size=(128, 128), fps=FPS, samples=0, camera=CameraConfig(distance=0.45)
        )
    )
    head, mouth = head_with_mouth_topology(24)
    if cavity is not None:
        mouth = dataclasses.replace(mouth, color=cavity)
    renderer.open(Scene(parts=(head, mouth), duration=frames / FPS, audio=AudioTrack(audio, RATE)))
    for i in range(frames):
        seen = i / FPS - picture_delay_s  # the picture shows the sound of `delay` ago
        opening = env[int(np.clip(seen * RATE, 0, len(env) - 1))] if seen >= 0 else 0.0
        renderer.draw(head_with_mouth_mesh(24, opening), i / FPS)
    renderer.close()


@pytest.mark.parametrize("delay_ms", [0.0, 80.0, -40.0])
def test_av_sync_finds_the_offset(tmp_path, delay_ms):
    path = tmp_path / "sync.mp4"
    make_video(path, delay_ms / 1000)
    result = load_av_sync().measure(path)
    assert result.correlation > 0.6
    assert abs(result.offset_ms - delay_ms) < 12.0, result
    x, y, w, h = result.region  # the dark mouth is below the centre of the frame
    assert 30 <= x + w / 2 <= 98 and 64 <= y + h / 2 <= 110, result.region


@pytest.mark.parametrize("cavity", [(0.0, 0.0, 0.0), (0.45, 0.2, 0.2), (0.5, 0.225, 0.225)])
def test_av_sync_does_not_depend_on_the_cavity_shade(tmp_path, cavity):
    """Black, or pale enough to sit at a fixed 'dark' threshold (here a third of the frame's
    median, luma ~55), where codec noise flips cavity pixels in and out: the mouth is still
    measured (a third of the median found -22 ms at correlation 0.20 for the last)."""
    path = tmp_path / "sync.mp4"
    make_video(path, 0.033, cavity)
    result = load_av_sync().measure(path)
    assert result.correlation > 0.6, result
    assert abs(result.offset_ms - 33.0) < 12.0, result


def test_av_sync_cli(tmp_path, capsys):
    path = tmp_path / "sync.mp4"
    make_video(path, 0.0)
    assert load_av_sync().main([str(path)]) == 0
    out = capsys.readouterr().out
    assert "within one frame" in out and "ms" in out


def test_av_sync_reads_the_stream_timestamps(tmp_path):
    """Audio delayed in the container (not in the samples) counts as the picture leading."""
    path, shifted = tmp_path / "sync.mp4", tmp_path / "shifted.mp4"
    make_video(path, 0.0)
    subprocess.run(
        ["ffmpeg", "-v", "error", "-y", "-i", str(path), "-itsoffset", "0.12", "-i", str(path),
         "-map", "0:v", "-map", "1:a", "-c", "copy", str(shifted)],
        check=True,
    )  # fmt: skip
    result = load_av_sync().measure(shifted)
    assert abs(result.offset_ms - -120.0) < 12.0, result
