"""The live loop poses each frame before it is due, for the media time heard when it shows:
how long the pose takes does not move the face off the sound, and a frame held up past its
time is posed again (pipeline/live/frames.py)."""

from __future__ import annotations

import statistics
import threading
import time

from mimika.pipeline.clock import WallClock
from mimika.pipeline.live.config import LiveConfig
from mimika.pipeline.live.frames import FrameLoop
from mimika.pipeline.scene import Mesh

FPS = 30
FRAMES = 45


class SlowAnimator:
    """Poses taking 1 ms and 25 ms in turn (a busy machine's spread), and one of 100 ms."""

    def __init__(self, stall_at: int | None = None) -> None:
        self.calls = 0
        self.stall_at = stall_at

    def mesh_at(self, t: float) -> Mesh:
        self.calls += 1
        if self.calls == self.stall_at:
            time.sleep(0.1)
        else:
            time.sleep(0.001 if self.calls % 2 else 0.025)
        return Mesh(vertices=(), time=t)


class Recorder:
    """A renderer that shows a frame the moment it is drawn."""

    needs_mesh = True

    def __init__(self) -> None:
        self.drawn: list[float] = []

    def draw(self, mesh: Mesh, t: float) -> None:
        self.drawn.append(t)


def offsets_ms(animator: SlowAnimator) -> list[float]:
    """Per frame: the media time drawn less the media time heard when it showed."""
    loop = FrameLoop(Recorder(), animator, LiveConfig(fps=FPS, frame_log="unused"), threading.Event())  # type: ignore[arg-type]
    clock = WallClock()
    clock.start()
    loop.run(clock, lambda now: None, lambda: False, until=lambda: loop.frames >= FRAMES)
    return [1000 * (drawn - heard) for drawn, _, heard in loop.frame_log[10:]]  # settled


def test_a_pose_that_takes_longer_or_shorter_does_not_move_the_face_off_the_sound() -> None:
    # posed for a clock read before the pose (as the loop did), the frames were off by half
    # the spread of the pose's time, 12 ms either way
    offsets = offsets_ms(SlowAnimator())
    assert statistics.median(abs(x) for x in offsets) < 6.0, offsets  # 0.5 ms on a quiet machine


def test_a_frame_held_up_past_its_time_is_posed_again() -> None:
    # a pose of 100 ms: without a second pose the frame showed over 60 ms behind the sound
    animator = SlowAnimator(stall_at=20)
    offsets = offsets_ms(animator)
    assert animator.calls > FRAMES  # posed again
    assert max(abs(x) for x in offsets) < 30.0, offsets
