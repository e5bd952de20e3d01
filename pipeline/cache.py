"""Arrays that cost seconds to compute and never change for the same input, kept on disk
between runs (an occlusion bake, an animator's seams and levels of detail), so that a run
starts in a fraction of a second the second time.

A kind of entry is a folder under $MIMIKA_CACHE_DIR, else $XDG_CACHE_HOME/mimika or
~/.cache/mimika (MIMIKA_CACHE_DIR empty: no disk cache); an entry is one .npz named by a
digest of everything it was computed from. A missing, unreadable or torn entry is simply
computed again; an entry is written to a temporary name and moved into place, so a reader
never sees half of one, and a read-only home only costs the time.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any, cast

import numpy as np

CACHE_ENV = "MIMIKA_CACHE_DIR"


def cache_folder(kind: str) -> Path | None:
    """Where entries of `kind` are kept, or None when the disk cache is off."""
    root = os.environ.get(CACHE_ENV)
    if root is not None:
        return Path(root) / kind if root else None
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mimika" / kind


def digest(*parts: object) -> str:
    """A key for the inputs: arrays by their dtype, shape and bytes, anything else by repr."""
    h = hashlib.blake2b(digest_size=16)
    for part in parts:
        if isinstance(part, np.ndarray):
            array = np.ascontiguousarray(part)
            h.update(f"{array.dtype.str}{array.shape}".encode())
            h.update(array.tobytes())
        else:
            h.update(repr(part).encode())
        h.update(b"\0")
    return h.hexdigest()


def load_arrays(kind: str, key: str) -> dict[str, np.ndarray] | None:
    """The entry, or None (absent, unreadable, torn, or no disk cache)."""
    folder = cache_folder(kind)
    if folder is None:
        return None
    try:
        with np.load(folder / f"{key}.npz") as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def save_arrays(kind: str, key: str, arrays: dict[str, np.ndarray]) -> None:
    """Keep the entry where the cache folder is writable; otherwise do nothing."""
    folder = cache_folder(kind)
    if folder is None:
        return
    name = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(dir=folder, suffix=".npz.part")
        with os.fdopen(handle, "wb") as out:
            np.savez(out, **cast("dict[str, Any]", arrays))  # savez's stub reads ** as allow_pickle
        os.replace(name, folder / f"{key}.npz")
    except OSError:  # a read-only home: computed again next run
        if name is not None:
            with contextlib.suppress(OSError):
                os.unlink(name)
