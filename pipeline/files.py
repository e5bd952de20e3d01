"""Writing a user's output so that a failure never leaves half a file under its name."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A temporary file beside `path`, renamed over it only when the block succeeds (and removed
    when it fails), so the old file survives a failed write. rw-r--r--, not mkstemp's rw-------."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o644)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


KINDS = (
    (stat.S_ISREG, "a regular file"),
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)
WAITS = ("a FIFO", "a socket")
"""Kinds whose open() or read can wait for ever for a writer that never comes."""


def file_kind(path: Path) -> str | None:
    """What `path` is, links followed ("a regular file", "a FIFO", ..., or "missing"), so an
    error can say so instead of "not found"; None when it cannot be looked at (open() says why)."""
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return "missing"
    except (OSError, ValueError):
        return None
    return next((kind for test, kind in KINDS if test(mode)), "a special file")


def check_regular_file(path: Path, key: str, devices: bool = False) -> None:
    """Refuse an input that is missing or not a regular file, before anything opens it;
    `devices` lets a device through for a reader that stops at a byte limit (/dev/zero)."""
    from .errors import ConfigError

    kind = file_kind(path)
    if kind == "missing":
        raise ConfigError(f"{key}: {path} does not exist")
    if kind not in (None, "a regular file") and not (devices and kind.endswith("device")):
        raise ConfigError(f"{key}: {path} is {kind}, not a regular file")


def check_output_file(path: Path, where: str) -> None:
    """Refuse an output before the work that fills it, as the renderer checks its -o: a folder
    that is missing or not writable, or a path that is not a regular file (atomic_output would
    rename over a device node). A full disk can still fail the write itself."""
    from .errors import ConfigError

    path = Path(path)
    folder = path.parent
    if not folder.is_dir():
        what = "does not exist" if file_kind(folder) == "missing" else "is not a folder"
        raise ConfigError(f"{where}: folder {folder} {what}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{where}: folder {folder} is not writable")
    kind = file_kind(path)
    if kind not in (None, "missing", "a regular file"):
        raise ConfigError(f"{where}: is {kind}, not a regular file")


def read_limited(path: Path, limit: int, where: str, env: str = "MIMIKA_MAX_FILE_BYTES") -> bytes:
    """At most `limit` bytes of `path`, refusing a longer one after reading `limit + 1`: a size
    check alone misses /dev/zero or a file that grows while it is read. A FIFO or socket is
    refused before open(), which would wait for ever for a writer."""
    from .errors import ConfigError

    kind = file_kind(path)
    if kind in WAITS:
        raise ConfigError(f"{where}: cannot read: {kind}, not a regular file")
    try:
        with open(path, "rb") as src:
            data = src.read(limit + 1)
    except FileNotFoundError:
        raise ConfigError(f"{where}: cannot read: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{where}: cannot read: a folder, not a file") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise ConfigError(
            f"{where}: more than {limit:,} bytes; the limit is {limit:,} (set {env} to raise it)"
        )
    return data
