"""mypy over the tree as it is installed: as the package `mimika`.

The checkout keeps pipeline/ and plugins/ at its top level and the build maps them to
mimika.pipeline and mimika.plugins; mypy cannot follow setuptools' editable import hook, so
this builds that view (a folder `mimika` of two links) in a temporary directory and checks it
with pyproject.toml's [tool.mypy]. Paths in the report are the checkout's own.

    python tools/typecheck.py        # exit status and report as mypy's
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pipeline", "plugins")


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="mimika-typecheck-") as scratch:
        view = Path(scratch) / "mimika"
        view.mkdir()
        for name in PACKAGES:
            (view / name).symlink_to(ROOT / name, target_is_directory=True)
        config = ["--config-file", str(ROOT / "pyproject.toml"), "--cache-dir", str(ROOT / ".mypy_cache")]
        command = [sys.executable, "-m", "mypy", *config, "-p", "mimika"]
        done = subprocess.run(command, cwd=scratch, capture_output=True, text=True)
    for stream, text in ((sys.stdout, done.stdout), (sys.stderr, done.stderr)):
        stream.write(text.replace("mimika/pipeline/", "pipeline/").replace("mimika/plugins/", "plugins/"))
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
