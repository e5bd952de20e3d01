"""`mimika render --transcript speech.TextGrid --audio speech.wav -o out.mp4`: an alignment
written by praatio drives the real pipeline (visemes mapper, NURBS head, H.264 + AAC)."""

from __future__ import annotations

import av
import numpy as np
from praatio import textgrid as praat

from mimika.pipeline.audio import write_wav

PHONES = [
    (0.12, 0.19, "HH"), (0.19, 0.33, "AA1"), (0.33, 0.40, "L"), (0.40, 0.60, "OW1"),
    (0.60, 0.75, "M"), (0.75, 0.95, "IY1"),
]  # fmt: skip


def mouth_and_brow(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h, w = frame.shape[:2]
    """The default profile frames a portrait: brows about 0.42 of the way down, lips at 0.73."""
    mouth = frame[int(0.66 * h) : int(0.82 * h), int(0.36 * w) : int(0.64 * w)]
    brow = frame[int(0.36 * h) : int(0.46 * h), int(0.38 * w) : int(0.62 * w)]
    return mouth.astype(np.float32), brow.astype(np.float32)


def test_render_textgrid_with_audio_to_mp4(tmp_path, mimika):
    grid = praat.Textgrid()
    grid.addTier(praat.IntervalTier("words", [(0.12, 0.60, "hello"), (0.60, 0.95, "me")], 0, 1.0))
    grid.addTier(praat.IntervalTier("phones", PHONES, 0, 1.0))
    grid.save(str(tmp_path / "speech.TextGrid"), format="long_textgrid", includeBlankSpaces=True)
    t = np.arange(22050) / 22050
    write_wav(tmp_path / "speech.wav", (0.3 * np.sin(2 * np.pi * 180 * t)).astype(np.float32), 22050)
    result = mimika(
        "render", "--transcript", "speech.TextGrid", "--audio", "speech.wav", "-o", "out.mp4",
        "--set", "renderer.size=[192,192]", cwd=tmp_path,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    with av.open(str(tmp_path / "out.mp4")) as container:
        assert {s.type for s in container.streams} == {"video", "audio"}
        assert container.streams.audio[0].codec_context.name == "aac"
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 30  # 1.0 s of audio at 30 fps
    closed, _ = mouth_and_brow(frames[1])  # t = 0.033 s, silence
    open_aa, _ = mouth_and_brow(frames[8])  # t = 0.267 s, inside AA1
    _, brow_a = mouth_and_brow(frames[1])
    _, brow_b = mouth_and_brow(frames[8])
    lips_m, _ = mouth_and_brow(frames[20])  # t = 0.667 s, inside M: lips closed again
    mouth_change = np.abs(open_aa - closed).mean()
    assert mouth_change > 8.0, mouth_change  # about 20 here
    assert mouth_change > 5 * np.abs(brow_b - brow_a).mean()  # the mouth moved, not the whole head
    assert np.abs(lips_m - closed).mean() < mouth_change / 2  # M shuts what AA opened
