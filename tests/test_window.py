"""Window renderer under a real X server (Xvfb started here): what the window shows,
Esc, the close button, resizing."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from xvfb_server import xvfb

from mimika.pipeline.clock import WallClock
from mimika.pipeline.live.config import LiveConfig
from mimika.pipeline.live.frames import FrameLoop
from mimika.pipeline.scene import Scene
from mimika.plugins.gl.camera import CameraConfig
from mimika.plugins.gl.offscreen import Offscreen
from mimika.plugins.gl.shapes import sphere_mesh, uv_sphere_topology
from mimika.plugins.gl.window import WindowRenderer

ROWS = 48
SIZE = (320, 240)
CAMERA = CameraConfig(distance=0.6, yaw=20.0, pitch=5.0)


@pytest.fixture(scope="module")
def display():
    with xvfb("1024x768x24") as name:
        old = os.environ.get("DISPLAY")
        os.environ["DISPLAY"] = name
        try:
            yield name
        finally:
            if old is None:
                os.environ.pop("DISPLAY", None)
            else:
                os.environ["DISPLAY"] = old


def open_window(**config) -> WindowRenderer:
    config.setdefault("size", SIZE)
    config.setdefault("samples", 0)
    renderer = WindowRenderer(WindowRenderer.Config(vsync=False, camera=CAMERA, **config))
    renderer.open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),)))
    return renderer


def pump(renderer: WindowRenderer, frames: int = 5, mouth_open: float = 0.0) -> None:
    for i in range(frames):
        renderer.draw(sphere_mesh(ROWS, ROWS, mouth_open=mouth_open), i / 60)
        if renderer.should_close:
            return
        time.sleep(0.01)


def x_screenshot(display: str, renderer: WindowRenderer) -> np.ndarray:
    from PIL import ImageGrab

    x, y = renderer.window._window.get_location()
    w, h = renderer.size
    return np.asarray(ImageGrab.grab(bbox=(x, y, x + w, y + h), xdisplay=display).convert("RGB"))


@pytest.mark.parametrize("samples", [0, 4])
def test_screenshot_matches_the_offscreen_frame(display, samples):
    renderer = open_window(samples=samples)
    try:
        pump(renderer, 5, mouth_open=1.0)
        assert renderer.last_swap_time > 0 and renderer.frames == 5
        assert renderer.samples == samples
        shot = x_screenshot(display, renderer)
    finally:
        renderer.close()
    offscreen = Offscreen(
        (uv_sphere_topology(ROWS, ROWS),),
        WindowRenderer.Config(size=SIZE, samples=0, camera=CAMERA, antialias="none"),  # as the window draws
    )
    try:
        expected = offscreen.image(sphere_mesh(ROWS, ROWS, mouth_open=1.0))
    finally:
        offscreen.release()
    assert shot.shape == expected.shape
    diff = np.abs(shot.astype(int) - expected).max(axis=2)
    assert expected.std() > 10
    # the offscreen frame is drawn upside down (rows come back top first): MSAA sample
    # positions mirror with it, so edge pixels may differ a little; nothing else may
    assert np.mean(diff > 8) < (0.005 if samples == 0 else 0.02), f"{np.mean(diff > 8):.4f} of pixels differ"
    assert diff.mean() < 1.0


class _Sphere:
    """The smallest animator the live loop draws: one sphere, the same at every time."""

    def topology(self):
        return (uv_sphere_topology(ROWS, ROWS),)

    def mesh_at(self, time_):
        return sphere_mesh(ROWS, ROWS)


@pytest.mark.parametrize("overlap", [True, False])
def test_the_live_loop_gives_each_frame_the_swap_that_showed_it(display, overlap):
    """With overlap a frame is swapped at the start of the next draw (swap_lag 1): the live
    loop's frame log pairs every frame with its own swap, not the one that came after its
    draw, and the compensation poses each frame about a period ahead to match."""
    renderer = open_window(overlap=overlap)
    drawn, swaps = [], []
    draw, swap = renderer.draw, renderer._swap
    renderer.draw = lambda mesh, t: (drawn.append(t), draw(mesh, t))  # type: ignore[method-assign]
    renderer._swap = lambda: (swap(), swaps.append(renderer.last_swap_time))  # type: ignore[method-assign]
    loop = FrameLoop(renderer, _Sphere(), LiveConfig(fps=60, frame_log="unused"), threading.Event())
    clock = WallClock()
    clock.start()
    try:
        assert renderer.swap_lag == (1 if overlap else 0)
        loop.run(clock, lambda now: None, lambda: False, until=lambda: loop.frames >= 40)
    finally:
        renderer.close()
    logged = loop.frame_log
    assert len(logged) == 40 - renderer.swap_lag and len(swaps) == len(logged)
    assert [media for media, _, _ in logged] == drawn[: len(logged)]
    assert [swap for _, swap, _ in logged] == swaps  # the k-th frame drawn is the k-th shown
    period = 1 / 60
    assert (loop.compensation > 0.5 * period) == overlap, loop.compensation


def _xlib():
    from pyglet.libs.x11 import xlib

    return xlib


def press_escape(renderer: WindowRenderer) -> None:
    """A real key press through the XTEST extension, as a keyboard would make it."""
    xlib = _xlib()
    xtst = ctypes.CDLL("libXtst.so.6")
    dpy = xlib.XOpenDisplay(None)
    try:
        xlib.XSetInputFocus(dpy, renderer.window._window._window, xlib.RevertToParent, xlib.CurrentTime)
        keycode = xlib.XKeysymToKeycode(dpy, 0xFF1B)  # XK_Escape
        for down in (True, False):
            xtst.XTestFakeKeyEvent(ctypes.c_void_p(ctypes.addressof(dpy.contents)), keycode, down, 0)
        xlib.XFlush(dpy)
    finally:
        xlib.XCloseDisplay(dpy)


def click_close_button(renderer: WindowRenderer) -> None:
    """What a window manager sends when the close button is clicked: WM_DELETE_WINDOW."""
    xlib = _xlib()
    dpy = xlib.XOpenDisplay(None)
    try:
        window = renderer.window._window._window
        event = xlib.XEvent()
        event.xclient.type = xlib.ClientMessage
        event.xclient.window = window
        event.xclient.message_type = xlib.XInternAtom(dpy, b"WM_PROTOCOLS", False)
        event.xclient.format = 32
        event.xclient.data.l[0] = xlib.XInternAtom(dpy, b"WM_DELETE_WINDOW", False)
        event.xclient.data.l[1] = xlib.CurrentTime
        xlib.XSendEvent(dpy, window, False, xlib.NoEventMask, ctypes.byref(event))
        xlib.XFlush(dpy)
    finally:
        xlib.XCloseDisplay(dpy)


@pytest.mark.parametrize("action", [press_escape, click_close_button])
def test_escape_and_close_button_set_should_close(display, action):
    renderer = open_window()
    try:
        pump(renderer, 2)
        assert not renderer.should_close
        action(renderer)
        deadline = time.monotonic() + 5
        while not renderer.should_close and time.monotonic() < deadline:
            pump(renderer, 1)
        assert renderer.should_close
    finally:
        renderer.close()
    renderer.close()  # twice is fine


def test_resize_keeps_the_head_centred(display):
    renderer = open_window(samples=4)
    try:
        pump(renderer, 2)
        renderer.window.size = (400, 200)
        deadline = time.monotonic() + 5
        while renderer.size != (400, 200) and time.monotonic() < deadline:
            pump(renderer, 1)
        assert renderer.size == (400, 200)
        pump(renderer, 2)
        screen = renderer.read_screen()
    finally:
        renderer.close()
    assert screen.shape == (200, 400, 3)
    lit = np.abs(screen.astype(int) - screen[0, 0]).sum(axis=2) > 30
    cols = np.nonzero(lit.any(axis=0))[0]
    rows = np.nonzero(lit.any(axis=1))[0]
    assert abs(cols.mean() - 200) < 20 and abs(rows.mean() - 100) < 20
    assert np.ptp(cols) < 1.3 * np.ptp(rows)  # still round: the aspect follows the window


def test_no_display_is_one_line_error(tmp_path):
    """In a fresh process (pyglet keeps its first display for the process's life)."""
    script = (
        "from mimika.pipeline.errors import StageError\n"
        "from mimika.pipeline.scene import Scene\n"
        "from mimika.plugins.gl.shapes import uv_sphere_topology\n"
        "from mimika.plugins.gl.window import WindowRenderer\n"
        "r = WindowRenderer(WindowRenderer.Config())\n"
        "try:\n"
        "    r.open(Scene(parts=(uv_sphere_topology(8, 8),)))\n"
        "except StageError as e:\n"
        "    print('StageError:', e)\n"
    )
    env = dict(os.environ, DISPLAY=":4242")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60)
    lines = run.stdout.strip().splitlines()
    assert run.returncode == 0, run.stderr
    assert len(lines) == 1 and lines[0].startswith("StageError: renderer window: cannot open a window"), lines
