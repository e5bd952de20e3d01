"""Live playback with the real espeak synthesizer into a real PulseAudio null sink: the sound
recorded from the sink's monitor is what espeak produced, and the frame log keeps the
mouth within 20 ms of the audio. Also `mimika say` end to end."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pulse_server
import pytest
from mimika_testplugin import OpenMapper, TriangleAnimator
from pulse_server import align

from mimika.pipeline.audio import concat_chunks
from mimika.pipeline.events import AudioChunk
from mimika.pipeline.live import LiveConfig, LiveDriver
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.stages import BuildContext
from mimika.pipeline.text import parse_marked_text
from mimika.plugins.core.null_renderer import NullRenderer
from mimika.plugins.pulse_sink.sink import PulseSink
from mimika.plugins.sounddevice_sink.sink import SounddeviceSink

pulse = pulse_server.pulse
ROOT = Path(__file__).resolve().parents[1]
TEXT = "Hello! [joy 60%] Nice to see you. Shall we talk for a while?"


def load_tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def espeak():
    registry = load_registry()
    if "espeak" not in registry.names("synthesizer"):
        pytest.fail("the espeak synthesizer plugin did not load")
    factory = registry.get("synthesizer", "espeak").factory
    return lambda: factory(factory.Config(), BuildContext(registry=registry))


@pytest.mark.parametrize(
    ("sink_class", "options"),
    [(PulseSink, {}), (SounddeviceSink, {"latency": 0.25})],  # 0.25: rides out this VM's stalls
    ids=["pulse", "sounddevice"],
)
def test_heard_is_synthesized_and_mouth_within_20ms(pulse, espeak, tmp_path, sink_class, options):
    synth = espeak()
    items = synth.synthesize(parse_marked_text(TEXT))
    reference = concat_chunks([i for i in items if isinstance(i, AudioChunk)])
    blocks_path, frames_path = tmp_path / "blocks.jsonl", tmp_path / "frames.jsonl"
    sink = sink_class(sink_class.Config(log=str(blocks_path), **options))
    config = LiveConfig(fps=60, frame_log=str(frames_path))
    driver = LiveDriver(synth, OpenMapper(), TriangleAnimator(), NullRenderer(), sink, config)
    words = []
    driver.on("word", lambda u, w: words.append(w.text))
    with driver:
        recorder = pulse.record()
        recorder.wait_started()
        handle = driver.say(TEXT)
        assert handle.wait(30)
        time.sleep(0.2)
        underruns, late = driver.underruns, sink.late_samples
        recorded = recorder.stop()
    assert handle.state == "done" and underruns == 0 and late == 0
    _, ncc = align(recorded, reference)
    assert ncc >= 0.99, f"what was heard is not what espeak synthesized (ncc {ncc:.4f})"
    assert "Nice" in words and words[0] == "Hello"

    sync = load_tool("sync_report")
    header, blocks = sync.read_jsonl(blocks_path)
    _, frames = sync.read_jsonl(frames_path)
    result = sync.report(frames, blocks, header["sample_rate"])
    assert result["dropped_blocks"] == 0
    assert result["max_abs_ms"] <= 20.0, sync.format_report(result)
    assert abs(result["median_ms"]) <= 5.0, sync.format_report(result)
    tool = [sys.executable, str(ROOT / "tools" / "sync_report.py")]
    cli = subprocess.run(
        [*tool, "--frames", str(frames_path), "--blocks", str(blocks_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert cli.returncode == 0 and "offset (drawn - heard)" in cli.stdout


@pytest.mark.parametrize("sink", ["pulse", "sounddevice"])
def test_mimika_say_speaks_headless_with_sound(pulse, mimika, tmp_path, sink):
    profile = tmp_path / "live.yaml"
    profile.write_text(
        "synthesizer: {use: espeak}\nmapper: {use: open}\nanimator: {use: triangle}\n"
        f"renderer: {{use: 'null', fps: 30}}\naudio: {{use: {sink}}}\n"
    )
    recorder = pulse.record()
    recorder.wait_started()
    result = mimika("-v", "say", "Hello there.", "--profile", str(profile))
    recorded = recorder.stop()
    assert result.returncode == 0, result.stderr
    assert "spoke " in result.stderr and "underruns" in result.stderr
    assert np.max(np.abs(recorded)) > 0.05, "nothing was heard"


def test_mimika_say_with_a_missing_device_is_one_line(pulse, mimika, tmp_path):
    profile = tmp_path / "live.yaml"
    profile.write_text(
        "synthesizer: {use: espeak}\nmapper: {use: open}\nanimator: {use: triangle}\n"
        "renderer: {use: 'null'}\naudio: {use: sounddevice, device: auto}\n"
    )
    result = mimika("say", "Hello.", "--profile", str(profile), "--set", "audio.device=no such card")
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "audio.use: null" in lines[0] and "no such card" in lines[0], result.stderr
