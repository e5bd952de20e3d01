"""Writing a user's output so that a failure never leaves half a file under its name."""

from __future__ import annotations

import contextlib
import os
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


def read_limited(path: Path, limit: int, where: str, env: str = "MIMIKA_MAX_FILE_BYTES") -> bytes:
    """At most `limit` bytes of `path`, refusing a longer one after reading `limit + 1`: a size
    check alone misses /dev/zero, a FIFO or a file that grows while it is read."""
    from .errors import ConfigError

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
