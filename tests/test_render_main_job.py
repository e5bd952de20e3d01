"""The main job end to end, as a user runs it: marked text in, an MP4 out, whose picture
and sound agree (measured from the file by tools/av_sync.py)."""

from __future__ import annotations

import subprocess

import av
import budgets
import pytest
from ci import missing
from conftest import run_mimika
from test_render_av_sync import load_av_sync

from mimika.pipeline.errors import PluginError
from mimika.pipeline.plugins import load_registry

pytestmark = budgets.RENDER


@pytest.fixture(scope="module")
def hello(tmp_path_factory):
    for kind, name in (("animator", "nurbs"), ("synthesizer", "espeak"), ("mapper", "visemes")):
        try:
            load_registry().get(kind, name)
        except PluginError:
            missing(f"the {kind} '{name}' is not installed")
    folder = tmp_path_factory.mktemp("main")
    result = run_mimika("-q", "render", "Hello! [joy] Nice to meet you.", "-o", "hello.mp4", cwd=folder)
    assert result.returncode == 0, result.stderr
    return folder / "hello.mp4"


def test_main_job_file_decodes_with_equal_durations(hello):
    check = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(hello), "-f", "null", "-"], capture_output=True, text=True
    )
    assert check.returncode == 0 and check.stderr == "", check.stderr
    with av.open(str(hello)) as container:
        video, audio = container.streams.video[0], container.streams.audio[0]
        assert (video.codec_context.name, audio.codec_context.name) == ("h264", "aac")
        assert (video.width, video.height) == (640, 640)
        fps = float(video.average_rate)
        durations = [float(s.duration * s.time_base) for s in (video, audio)]
    assert durations[0] > 1.0
    assert abs(durations[0] - durations[1]) <= 1 / fps


def test_main_job_mouth_leads_its_sound_by_0_to_60_ms(hello):
    """The mouth leads its sound by the mapper's lead (47 ms) and never lags it: the lead
    measured in the pixels lies in 0-60 ms, the bar tools/bench_lipsync.py holds."""
    result = load_av_sync().measure(hello)
    assert result.correlation > 0.4, result
    assert 0.0 <= result.lead_ms <= 60.0, result
