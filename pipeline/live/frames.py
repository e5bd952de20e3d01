"""The live render loop: draw the face at the media time being heard, frame after frame.

Its own piece because it is the part that owns the window: it opens and closes the
renderer, paces frames at `fps`, poses each frame before it is due, and measures the
compensation (time from the frame's draw to its buffer swap, plus `display_latency`) by
which the pose drawn is ahead of the clock, so that the pose is the one heard when the
frame shows. The driver
(pipeline/live/driver.py) gives it the clock and a per-frame callback for its bookkeeping.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from ..clock import Clock
from ..errors import StageError
from ..scene import Mesh, Scene
from ..stages import Animator, Renderer
from ..view import fit_detail
from .config import LiveConfig

log = logging.getLogger(__name__)

NULL_RENDERER_HINT = "set renderer.use: null to run without a window"

STALE_AFTER = 0.25
"""Periods late (or the pose's own time, if longer) after which a frame posed ahead is posed
again before it is drawn: held up by another thread or a busy machine, it would show late.
Not sooner: on a busy machine most frames start a little late, and posing each twice would
make it busier."""


class FrameLoop:
    """Opens the renderer and draws at `fps` the face posed for the media time heard when each
    frame shows: `animator.mesh_at(clock.now() + time to the frame + compensation)`."""

    def __init__(
        self, renderer: Renderer | None, animator: Animator | None, config: LiveConfig, stop: threading.Event
    ) -> None:
        self.renderer, self.animator, self.config = renderer, animator, config
        self.stop = stop
        """Set to end the loop; the loop sets it when the window asks to close."""
        self.compensation = config.compensation if config.compensation is not None else 0.0
        self.pose_seconds = 0.0
        """How long a pose takes (a running mean): a frame posed again late is posed this far ahead."""
        self.period = 1.0 / 60.0
        """Seconds between frames (set by run())."""
        self.frames = 0
        self.frame_log: list[tuple[float, float, float]] = []
        """(media time drawn, swap time, media time heard at the swap) per frame."""
        self.record_frames = bool(config.frame_log)

    def open(self) -> None:
        """Open the window on the animator's topology; a StageError that says how to do without."""
        renderer, animator = self.renderer, self.animator
        if renderer is None or animator is None:
            return
        try:
            fit_detail(animator, renderer)
            renderer.open(Scene(parts=animator.topology(), duration=None))
        except StageError as exc:
            raise StageError(f"{exc}; {NULL_RENDERER_HINT}") from None
        except Exception as exc:
            name = type(renderer).__name__
            raise StageError(
                f"renderer {name} could not open: {type(exc).__name__}: {exc}; {NULL_RENDERER_HINT}"
            ) from None

    def serve(
        self,
        clock: Clock,
        on_frame: Callable[[float], None],
        fail: Callable[[StageError], None],
        failed: Callable[[], bool],
        ready: threading.Event | None = None,
        until: Callable[[], bool] | None = None,
    ) -> None:
        """open(), run(), close(), every error passed to `fail`. With `ready` (the loop in a
        thread of its own) that is set once the window is open or could not open; without,
        a window that cannot open raises too."""
        try:
            self.open()
        except StageError as exc:
            fail(exc)
            if ready is not None:
                ready.set()
                return
            raise
        if ready is not None:
            ready.set()
        try:
            self.run(clock, on_frame, failed, until)
        except StageError as exc:
            fail(exc)
        except Exception as exc:
            fail(StageError(f"render loop failed: {type(exc).__name__}: {exc}"))
        finally:
            self.close()

    def run(
        self,
        clock: Clock,
        on_frame: Callable[[float], None],
        failed: Callable[[], bool],
        until: Callable[[], bool] | None = None,
    ) -> None:
        """Frames until `stop` is set, `failed()`, `until()`, or the window asks to close
        (which sets `stop`). `on_frame(now)` runs first in each frame, with the clock read."""
        renderer, stop = self.renderer, self.stop
        media_at = getattr(clock, "media_at", None)
        fps = self.config.fps or float(getattr(getattr(renderer, "config", None), "fps", 0) or 60.0)
        period = self.period = 1.0 / fps
        measured = self.config.compensation is None
        # a renderer that swaps a frame a draw or more later (WindowRenderer.swap_lag): the
        # swap after a draw belongs to the frame drawn that many draws before
        lag = int(getattr(renderer, "swap_lag", 0) or 0) if renderer is not None else 0
        # a renderer that poses the face itself (draw_pose) is given the clock at its draw
        drawing = renderer is not None and self.animator is not None
        ahead = drawing and bool(getattr(renderer, "needs_mesh", True))
        unshown: deque[tuple[float, float]] = deque()
        """(draw started, media time drawn) of the frames whose swap is still to come."""
        next_frame = time.monotonic()
        while not stop.is_set() and not failed():
            if until is not None and until():
                break
            on_frame(clock.now())
            # the next frame is posed before it is due, for the media time heard when it will
            # show: the pose's time (ms, several more when the machine is busy, and the mapper's
            # bookkeeping before it) is slack before the frame, not a delay between the clock
            # read for the pose and the swap; only the draw's time to the swap is predicted
            now = time.monotonic()
            # due when the pose is done at the soonest: a loop running behind draws a pose
            # ready, not the clock's reading before it
            due = max(next_frame, now + self.pose_seconds)
            drawn = clock.now() + (due - now) + self.compensation
            mesh = self._posed(drawn) if ahead else None
            delay = due - time.monotonic()
            if delay > 0 and stop.wait(delay):
                break
            if ahead and time.monotonic() - due > max(STALE_AFTER * period, self.pose_seconds):
                drawn = clock.now() + self.pose_seconds + self.compensation  # posed again, for now
                mesh = self._posed(drawn)
            sampled = time.monotonic()
            if drawing:
                assert renderer is not None  # in `drawing`
                if mesh is not None:
                    renderer.draw(mesh, drawn)
                else:  # it poses the face itself: no tessellation here for nothing
                    drawn = clock.now() + self.compensation
                    renderer.draw_pose(drawn)
                swap = getattr(renderer, "last_swap_time", None) or time.monotonic()
                if getattr(renderer, "should_close", False):
                    stop.set()
            else:
                swap = time.monotonic()
            unshown.append((sampled, drawn))
            if len(unshown) > lag:
                self._shown(*unshown.popleft(), swap, measured, media_at, clock)
            self.frames += 1
            next_frame += period
            if next_frame < time.monotonic() - period:  # fell more than a frame behind: start afresh
                next_frame = time.monotonic()

    def _posed(self, drawn: float) -> Mesh:
        """The face for media time `drawn`, posed now; how long that took joins pose_seconds."""
        assert self.animator is not None  # only a loop with an animator poses ahead
        start = time.monotonic()
        mesh = self.animator.mesh_at(drawn)
        took = min(time.monotonic() - start, self.period)  # a stall is not a pose's time
        self.pose_seconds += (took - self.pose_seconds) * 0.1
        return mesh

    def _shown(
        self,
        sampled: float,
        drawn: float,
        swap: float,
        measured: bool,
        media_at: Callable[[float], float] | None,
        clock: Clock,
    ) -> None:
        """A frame reached the screen at `swap`: the compensation follows the time from its
        draw to then, and the sync log records it."""
        if measured:
            latency = swap - sampled + self.config.display_latency
            self.compensation += (latency - self.compensation) * (0.3 if self.frames < 10 else 0.05)
        if self.record_frames:  # what is heard at the swap: only the sync log needs it
            # a clock without media_at is read now, a draw after the swap with overlap: back to the swap
            heard = media_at(swap) if media_at is not None else clock.now() - (time.monotonic() - swap)
            self.frame_log.append((drawn, swap, heard))

    def close(self) -> None:
        """Close the renderer; a failure there is logged, not raised (the session is over)."""
        if self.renderer is not None:
            try:
                self.renderer.close()
            except Exception as exc:
                log.warning("renderer close failed: %s", exc)

    def write_log(self) -> None:
        """The frame log as JSON lines to `frame_log`, when the profile asks for one."""
        if not self.config.frame_log:
            return
        with Path(self.config.frame_log).open("w", encoding="utf-8") as out:
            out.write(json.dumps({"kind": "frames", "compensation": self.compensation}) + "\n")
            for drawn, swap, heard in self.frame_log:
                out.write(json.dumps({"media": drawn, "swap": swap, "heard": heard}) + "\n")
