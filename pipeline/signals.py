"""SIGTERM and SIGHUP as exceptions, so a killed render still runs its clean-up.

By default either signal ends Python at once: no `finally`, no `except`, so the
encoder's hidden `.NAME.XXXX.part.mp4` stays behind for good. Inside
`terminate_cleanly()` they raise `Terminated` instead (a BaseException, as
KeyboardInterrupt is, so that no `except Exception` swallows it) and the command
exits 128 + the signal number, as a shell expects of a process killed by it.

An exception can still land between the moment a file is created and the moment
its name is kept for the clean-up (inside `mkstemp`); `signals_deferred()` holds a
signal back over such a step and raises it right after.

Nor may it land in Python code that a C library calls while it builds its objects and
whose failure it does not check: moderngl's program() crashed the process (SIGSEGV) where a
SIGTERM came at that moment. A plugin names such a library with `hold_signals_in()`; a signal
that arrives inside its Python code is sent again 10 ms later, when the call is over.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType, ModuleType
from typing import ParamSpec, TypeVar

from .errors import StageError

P = ParamSpec("P")
R = TypeVar("R")
HANDLED: tuple[signal.Signals, ...] = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)


class Terminated(BaseException):
    """Raised in the main thread when SIGTERM or SIGHUP arrives."""

    def __init__(self, signo: int) -> None:
        self.signo = signo
        super().__init__(f"terminated by {signal.Signals(signo).name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signo


class Interrupted(StageError):
    """Ctrl-C (SIGINT) during a run that cleaned up after itself: exit 130, as a shell expects."""

    exit_code = 130


class _State:
    deferring = 0
    """Depth of signals_deferred() blocks: a signal arriving inside one waits for its end."""
    pending: int | None = None
    terminated = False
    """Terminated was raised once; a second SIGTERM must not break into the clean-up."""
    held_in: tuple[str, ...] = ()
    """Folders of the libraries whose Python code a signal must not raise in."""


RESEND_AFTER = 0.01
"""Seconds after which a signal that came inside a held library's code is sent again."""


def hold_signals_in(*modules: ModuleType) -> None:
    """A signal that arrives while the Python code of `modules` (a package's folder, or a
    module's file) runs is raised only once that code has returned: for a C extension that
    calls its Python half and crashes on an exception it did not expect (moderngl)."""
    for module in modules:
        path = os.path.abspath(module.__file__ or "")
        held = os.path.dirname(path) + os.sep if hasattr(module, "__path__") else path
        if held not in _State.held_in:
            _State.held_in += (held,)


def _in_held_library(frame: FrameType | None) -> bool:
    return frame is not None and frame.f_code.co_filename.startswith(_State.held_in)


def _deliver(signo: int) -> None:
    if signo == signal.SIGINT:
        raise KeyboardInterrupt
    if not _State.terminated:
        _State.terminated = True
        raise Terminated(signo)


def _handler(signo: int, frame: FrameType | None) -> None:
    if _State.deferring:
        _State.pending = _State.pending or signo
        return
    if _in_held_library(frame):
        threading.Timer(RESEND_AFTER, os.kill, (os.getpid(), signo)).start()
        return
    _deliver(signo)


def _installable(signo: signal.Signals) -> bool:
    """Only where the default stands: an ignored signal (nohup, `&` in a script) stays ignored."""
    current = signal.getsignal(signo)
    if signo == signal.SIGINT:
        return current is signal.default_int_handler
    return current is signal.SIG_DFL


@contextlib.contextmanager
def terminate_cleanly() -> Iterator[None]:
    """Within the block SIGTERM and SIGHUP raise Terminated, and Ctrl-C KeyboardInterrupt as
    usual, each held back over a signals_deferred() step."""
    previous = {signo: signal.signal(signo, _handler) for signo in HANDLED if _installable(signo)}
    _State.terminated, _State.pending = False, None
    try:
        yield
    finally:
        for signo, old in previous.items():
            signal.signal(signo, old)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """A step a signal must not break into (a file created, its name not yet kept): the signal
    is raised when the step is done. Without terminate_cleanly() around it, a plain block."""
    _State.deferring += 1
    try:
        yield
    finally:
        _State.deferring -= 1
    if not _State.deferring and _State.pending is not None:
        signo, _State.pending = _State.pending, None
        _deliver(signo)


def cleans_up_on_signals(function: Callable[P, R]) -> Callable[P, R]:
    """`function` run inside terminate_cleanly(): for the commands that write files."""

    @functools.wraps(function)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with terminate_cleanly():
            return function(*args, **kwargs)

    return wrapper
