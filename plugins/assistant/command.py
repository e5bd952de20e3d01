"""The `command` responder: one run of an external program per turn.

The user's line goes to the program's stdin (then stdin is closed); whatever the
program prints is spoken as it streams, sentence by sentence, so a slow program
(a local language model, say) starts being heard before it has finished. A turn
that runs past `timeout` seconds is stopped; a program that fails ends the turn
with one line naming it, its exit status and the last line it wrote to stderr.
"""

from __future__ import annotations

import codecs
import contextlib
import os
import queue
import shlex
import shutil
import subprocess
import threading
import time
from collections import deque
from collections.abc import Iterator
from pathlib import Path

from pydantic import Field, field_validator

from mimika.pipeline.api import BuildContext, ConfigError, StageConfig, StageError

from .responders import Responder

_EOF = object()


class CommandResponder(Responder["CommandResponder.Config"]):
    class Config(StageConfig):
        command: str | list[str]
        """The program and its arguments: a shell-like string ("python3 bot.py") or a list."""
        timeout: float = Field(30.0, gt=0)
        """Seconds one turn may take, from start to the program's exit."""
        cwd: str | None = None
        """Folder to run the program in (relative to the working folder)."""

        @field_validator("command")
        @classmethod
        def _not_empty(cls, value: str | list[str]) -> str | list[str]:
            if not (shlex.split(value) if isinstance(value, str) else value):
                raise ValueError("must name a program")
            return value

    def __init__(
        self, config: CommandResponder.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        self.argv = shlex.split(cfg.command) if isinstance(cfg.command, str) else list(cfg.command)
        self.cwd = self.context.resolve(cfg.cwd) if cfg.cwd else None
        if self.cwd is not None and not self.cwd.is_dir():
            raise ConfigError(f"responder command: cwd: folder {self.cwd} does not exist")
        program = self.argv[0]
        if os.sep in program:
            path = Path(program) if self.cwd is None else self.cwd / program
            found = str(path) if path.is_file() and os.access(path, os.X_OK) else None
        else:
            found = shutil.which(program)
        if found is None:
            raise ConfigError(f"responder command: command: program '{program}' not found or not executable")
        self.name = Path(program).name
        self._process: subprocess.Popen | None = None

    def respond(self, line: str) -> Iterator[str]:
        cfg = self.config
        deadline = time.monotonic() + cfg.timeout
        try:
            process = subprocess.Popen(
                self.argv,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                cwd=self.cwd,
                start_new_session=True,
            )
        except OSError as exc:
            raise StageError(f"responder command: cannot run '{self.name}': {exc.strerror or exc}") from None
        self._process = process
        pieces: queue.Queue = queue.Queue()
        stderr_tail: deque[str] = deque(maxlen=5)
        threads = [
            threading.Thread(target=_feed_stdin, args=(process, line), daemon=True),
            threading.Thread(target=_read_stdout, args=(process, pieces), daemon=True),
            threading.Thread(target=_read_stderr, args=(process, stderr_tail), daemon=True),
        ]
        for thread in threads:
            thread.start()
        try:
            while True:
                remaining = deadline - time.monotonic()
                try:
                    piece = pieces.get(timeout=max(remaining, 0.0))
                except queue.Empty:
                    raise StageError(
                        f"responder command: '{self.name}' ran past its timeout of {cfg.timeout:g} s; "
                        "stopped it"
                    ) from None
                if piece is _EOF:
                    break
                yield piece
            try:
                status = process.wait(timeout=max(deadline - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                raise StageError(
                    f"responder command: '{self.name}' closed its output but did not exit within "
                    f"its timeout of {cfg.timeout:g} s; stopped it"
                ) from None
            threads[2].join(timeout=1.0)
            if status != 0:
                why = f"killed by signal {-status}" if status < 0 else f"exited with status {status}"
                last = next((s for s in reversed(stderr_tail) if s.strip()), "")
                detail = f": {last.strip()}" if last else ""
                raise StageError(f"responder command: '{self.name}' {why}{detail}")
        finally:
            _kill(process)
            for thread in threads:
                thread.join(timeout=1.0)
            _close_pipes(process)
            self._process = None

    def close(self) -> None:
        if self._process is not None:
            _kill(self._process)


def _feed_stdin(process: subprocess.Popen, line: str) -> None:
    try:
        assert process.stdin is not None
        process.stdin.write((line.rstrip("\n") + "\n").encode("utf-8"))
        process.stdin.close()
    except (BrokenPipeError, OSError, ValueError):
        pass  # the program did not read its input; that is its business


def _read_stdout(process: subprocess.Popen, pieces: queue.Queue) -> None:
    assert process.stdout is not None
    decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")
    fd = process.stdout.fileno()
    try:
        while True:
            data = os.read(fd, 4096)
            if not data:
                break
            text = decoder.decode(data)
            if text:
                pieces.put(text)
        tail = decoder.decode(b"", final=True)
        if tail:
            pieces.put(tail)
    except OSError:
        pass
    finally:
        pieces.put(_EOF)


def _read_stderr(process: subprocess.Popen, tail: deque[str]) -> None:
    assert process.stderr is not None
    try:
        for raw in process.stderr:
            tail.append(raw.decode("utf-8", errors="replace"))
    except (OSError, ValueError):
        pass


def _kill(process: subprocess.Popen) -> None:
    """Kill the program's whole session (its children hold our pipes too) if it still runs."""
    if process.poll() is None:
        try:
            os.killpg(process.pid, 9)
        except OSError:
            process.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=2.0)


def _close_pipes(process: subprocess.Popen) -> None:
    for stream in (process.stdin, process.stdout, process.stderr):
        if stream is not None:
            with contextlib.suppress(OSError):
                stream.close()
