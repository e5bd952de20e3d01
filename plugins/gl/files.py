"""Output-path checks and atomic writes, so a failed run leaves nothing under the final name."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from mimika.pipeline.api import ConfigError


def check_output_file(path: Path, suffixes: tuple[str, ...], key: str = "renderer.path") -> Path:
    """`path` resolved, with a known suffix and a writable folder; else a ConfigError."""
    path = Path(path).expanduser()
    if path.suffix.lower() not in suffixes:
        known = ", ".join(suffixes)
        what = f"extension '{path.suffix}'" if path.suffix else "no extension"
        raise ConfigError(f"{key}: '{path}' has {what}; use one of {known}")
    check_writable_dir(path.parent if str(path.parent) else Path("."), key, path)
    if path.is_dir():
        raise ConfigError(f"{key}: '{path}' is a directory, not a file")
    return path


def check_writable_dir(folder: Path, key: str, path: Path | None = None) -> None:
    shown = path if path is not None else folder
    if not folder.exists():
        raise ConfigError(f"{key}: cannot write '{shown}': folder '{folder}' does not exist")
    if not folder.is_dir():
        raise ConfigError(f"{key}: cannot write '{shown}': '{folder}' is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}: cannot write '{shown}': folder '{folder}' is not writable")


def temporary_sibling(path: Path, key: str = "renderer.path") -> Path:
    """A fresh, hidden file name next to `path` with the same suffix (renamed over it on success)."""
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{path.suffix}", dir=path.parent)
    except OSError as exc:
        raise ConfigError(f"{key}: cannot write '{path}': {exc.strerror or exc}") from None
    os.close(fd)
    os.chmod(name, 0o666 & ~umask())  # mkstemp makes it private; the output should not be
    return Path(name)


def umask() -> int:
    """The process umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
