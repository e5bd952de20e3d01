"""Video renderer: real H.264/AAC and VP9/Opus files, decoded back with PyAV and ffmpeg."""

from __future__ import annotations

import os
import subprocess
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from mimika.pipeline.errors import ConfigError, StageError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.profile import load_profile
from mimika.pipeline.scene import AudioTrack, Mesh, Scene
from mimika.plugins.gl.camera import CameraConfig
from mimika.plugins.gl.shapes import sphere_vertices, uv_sphere_topology
from mimika.plugins.gl.video import VideoRenderer, frame_rate

ROWS = 32
H264, AAC, VP9, OPUS = (av.Codec(name, "r").id for name in ("h264", "aac", "vp9", "opus"))
FPS = 25.0


def tone(seconds: float, rate: int = 22050) -> AudioTrack:
    t = np.arange(int(seconds * rate)) / rate
    return AudioTrack((0.3 * np.sin(2 * np.pi * 330 * t)).astype(np.float32), rate)


def render(path, frames: int, audio: AudioTrack | None, **config) -> VideoRenderer:
    config.setdefault("size", (96, 96))
    renderer = VideoRenderer(
        VideoRenderer.Config(path=path, fps=FPS, camera=CameraConfig(distance=0.5), **config)
    )
    renderer.open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),), duration=frames / FPS, audio=audio))
    for i in range(frames):
        opening = 1.0 if (i // 5) % 2 else 0.0
        renderer.draw(Mesh(vertices=(sphere_vertices(ROWS, ROWS, mouth_open=opening),)), i / FPS)
    renderer.close()
    return renderer


def durations(path) -> dict[str, float]:
    with av.open(str(path)) as container:
        return {s.type: float(s.duration * s.time_base) for s in container.streams if s.duration}


def ffmpeg_errors(path) -> str:
    run = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(path), "-f", "null", "-"], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    return run.stderr


def decode_all(path) -> tuple[list[np.ndarray], np.ndarray]:
    images, audio = [], []
    with av.open(str(path)) as container:
        for frame in container.decode(*container.streams):
            if isinstance(frame, av.VideoFrame):
                images.append(frame.to_ndarray(format="rgb24"))
            else:
                audio.append(frame.to_ndarray().reshape(-1))
    return images, np.concatenate(audio) if audio else np.zeros(0)


@pytest.mark.parametrize("suffix, codecs", [(".mp4", (H264, AAC)), (".webm", (VP9, OPUS))])
def test_video_decodes_with_matching_audio(tmp_path, suffix, codecs):
    path = tmp_path / f"out{suffix}"
    render(path, 30, tone(1.13))  # audio longer than the video: trimmed to 30 frames
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left over
    with av.open(str(path)) as container:
        video, audio = container.streams.video[0], container.streams.audio[0]
        assert (video.codec_context.codec.id, audio.codec_context.codec.id) == codecs
        assert container.streams.video[0].codec_context.pix_fmt == "yuv420p"
    assert ffmpeg_errors(path) == ""
    images, audio = decode_all(path)
    assert len(images) == 30
    d = durations(path) if suffix == ".mp4" else {"video": 30 / FPS, "audio": len(audio) / 48000}
    assert abs(d["video"] - 30 / FPS) < 1e-6
    assert abs(d["audio"] - d["video"]) <= 1 / FPS
    assert np.sqrt(np.mean(audio**2)) > 0.1  # the tone is there
    # the mouth opens on frames 5-9 and closes on 10-14: the pictures differ, and repeat
    opened = np.abs(images[7].astype(int) - images[2]).sum(axis=2) > 12
    assert opened.sum() > 20
    assert (np.abs(images[2].astype(int) - images[12]).sum(axis=2) > 12).sum() < opened.sum() / 4


def test_short_audio_is_padded_with_silence(tmp_path):
    path = tmp_path / "pad.mp4"
    render(path, 25, tone(0.3))
    d = durations(path)
    assert abs(d["audio"] - d["video"]) <= 1 / FPS
    _, audio = decode_all(path)
    rate = 22050
    assert np.abs(audio[int(0.6 * rate) : int(0.9 * rate)]).max() < 1e-3


def test_video_without_audio(tmp_path):
    path = tmp_path / "silent.mp4"
    render(path, 5, None)
    with av.open(str(path)) as container:
        assert [s.type for s in container.streams] == ["video"]
        assert container.streams.video[0].frames == 5


def test_ntsc_rate_is_exact():
    assert frame_rate(30000 / 1001) == Fraction(30000, 1001)
    assert frame_rate(29.97) == Fraction(2997, 100)
    assert frame_rate(30.0) == 30


def test_bad_output_paths(tmp_path):
    cases = [
        (tmp_path / "nope" / "a.mp4", ConfigError, "folder .* does not exist"),
        (tmp_path / "a.avi", ConfigError, r"extension '\.avi'.*\.mp4"),
        (tmp_path / "noext", ConfigError, "no extension"),
    ]
    for path, error, message in cases:
        with pytest.raises(error, match=message) as err:
            render(path, 2, None)
        assert "\n" not in str(err.value)
        assert str(path) in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_folders(tmp_path):
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(ConfigError, match="is not a folder"):
        render(a_file / "a.mp4", 2, None)
    if os.geteuid() != 0:
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o500)
        with pytest.raises(ConfigError, match="not writable"):
            render(folder / "a.mp4", 2, None)
    elif Path("/proc/self").is_dir():  # root may write anywhere on disk, but not into /proc
        with pytest.raises(ConfigError, match=r"cannot write '/proc/mimika-test\.mp4'") as err:
            render(Path("/proc/mimika-test.mp4"), 2, None)
        assert "\n" not in str(err.value)


def test_odd_size_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"renderer\.size: 95x96 must be even"):
        render(tmp_path / "odd.mp4", 2, None, size=(95, 96))


def test_profile_sizes_are_one_line_errors():
    registry = load_registry()
    for size in ("[0, 0]", "[100000, 100000]"):
        with pytest.raises(ConfigError, match=r"renderer\.size: .*out of range") as err:
            load_profile("default", registry, [f"renderer.size={size}"], sections=["renderer"])
        assert "\n" not in str(err.value)


def test_failed_run_leaves_no_file(tmp_path):
    """As the offline driver does: an error while drawing, then abort()."""
    path = tmp_path / "fail.mp4"
    renderer = VideoRenderer(VideoRenderer.Config(path=path, size=(64, 64)))
    renderer.open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),), duration=1.0, audio=tone(1.0)))
    renderer.draw(Mesh(vertices=(sphere_vertices(ROWS, ROWS),)), 0.0)
    with pytest.raises(StageError, match="expected float32"):
        renderer.draw(Mesh(vertices=(np.zeros((3, 6), np.float32),)), 1 / 30)
    renderer.abort()
    renderer.close()
    assert list(tmp_path.iterdir()) == []


def test_close_with_missing_frames_writes_nothing(tmp_path):
    path = tmp_path / "short.mp4"
    renderer = VideoRenderer(VideoRenderer.Config(path=path, size=(64, 64), fps=10))
    renderer.open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),), duration=1.0))
    renderer.draw(Mesh(vertices=(sphere_vertices(ROWS, ROWS),)), 0.0)
    with pytest.raises(StageError, match="only 1 of 10 frames"):
        renderer.close()
    assert list(tmp_path.iterdir()) == []


def test_output_has_ordinary_permissions(tmp_path):
    path = tmp_path / "perm.mp4"
    render(path, 2, None)
    mask = os.umask(0o022)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_bad_encoder_settings_are_one_line_profile_errors():
    registry = load_registry()
    for override, message in [
        ("renderer.preset=fastest", r"renderer\.preset: input should be 'ultrafast'"),
        ("renderer.crf=99", r"renderer\.crf: input should be less than or equal to 51"),
    ]:
        with pytest.raises(ConfigError, match=message) as err:
            load_profile("default", registry, [override], sections=["renderer"])
        assert "\n" not in str(err.value)
