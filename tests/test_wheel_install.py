"""The built wheel on its own: installed with its core dependencies only into a fresh venv
outside the checkout, it finds its profiles and renders the main job, and names the extra each
other plugin lacks; with one plugin's dependency (moderngl) removed, every other plugin still
loads and the null renderer still renders. Needs pip to reach the package index (or its
cache); skips where it cannot, except under CI."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import budgets
import pytest
from ci import missing
from conftest import ROOT

pytestmark = budgets.BUILD


def _run(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    # nothing of the checkout's test set-up leaks in: no testdist on the path, no test profiles
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MIMIKA_PROFILE_PATH")}
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A venv holding the wheel built from this tree and its core dependencies (no extras), at
    the lock's versions."""
    base = tmp_path_factory.mktemp("wheel")
    source = base / "source"  # setuptools builds in the source folder: keep its build/ out of the checkout
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".*", "build", "*.egg-info", "__pycache__"))
    build = _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(base), str(source)], base
    )
    assert build.returncode == 0, build.stderr
    wheel = next(base.glob("mimika-*.whl"))
    env_dir = base / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    install = _run(
        [str(python), "-m", "pip", "install", "-q", "-c", str(ROOT / "constraints.txt"), str(wheel)], base
    )
    if install.returncode != 0:
        missing(f"pip could not install the wheel here: {install.stderr[-2000:]}")
    return env_dir


def test_the_wheel_ships_its_profiles_and_renders(installed: Path, tmp_path: Path) -> None:
    mimika = str(installed / "bin" / "mimika")
    check = _run([mimika, "check", "default"], tmp_path)
    assert check.returncode == 0, check.stderr
    assert "ok (synthesizer espeak" in check.stdout
    render = _run([mimika, "render", "Hi.", "-o", "hi.mp4", "--set", "renderer.size=[96,96]"], tmp_path)
    assert render.returncode == 0, render.stderr
    assert (tmp_path / "hi.mp4").stat().st_size > 1000


EXTRAS = {
    "sounddevice": "live",
    "listen": "listen",
    "align": "align",
    "web": "web",
    "pyttsx3": "pyttsx3",
    "piper": "piper",
}


def test_the_core_install_names_each_missing_extra(installed: Path, tmp_path: Path) -> None:
    mimika = str(installed / "bin" / "mimika")
    listing = _run([mimika, "plugins"], tmp_path)
    assert listing.returncode == 0, listing.stderr
    rows = {line.split()[0]: line for line in listing.stdout.splitlines() if line.strip()}
    for plugin, extra in EXTRAS.items():
        assert f"NOT INSTALLED (pip install 'mimika[{extra}]')" in rows[plugin], rows[plugin]
    for plugin in ("core", "espeak", "visemes", "nurbs", "gl", "interop"):
        assert "NOT INSTALLED" not in rows[plugin] and "FAILED" not in rows[plugin], rows[plugin]
    named = _run([mimika, "render", "Hi.", "-o", "hi.mp4", "--set", "audio.use=sounddevice"], tmp_path)
    assert named.returncode == 2 and named.stderr.count("\n") == 1, named.stderr
    assert (
        "audio 'sounddevice' (plugin 'sounddevice') is not installed: pip install 'mimika[live]'"
        in named.stderr
    )


def test_a_missing_dependency_skips_only_its_plugin(installed: Path, tmp_path: Path) -> None:
    python = str(installed / "bin" / "python")
    removed = _run([python, "-m", "pip", "uninstall", "-y", "-q", "moderngl"], tmp_path)
    assert removed.returncode == 0, removed.stderr
    mimika = str(installed / "bin" / "mimika")
    listing = _run([mimika, "plugins"], tmp_path)
    assert listing.returncode == 0, listing.stderr
    assert "Traceback" not in listing.stderr
    rows = {line.split()[0]: line for line in listing.stdout.splitlines() if line.strip()}
    assert "FAILED" in rows["gl"] and "moderngl" in rows["gl"]
    for name in ("core", "espeak", "visemes", "nurbs", "interop", "assistant"):
        assert "FAILED" not in rows[name], rows[name]
    render = _run([mimika, "render", "Hi.", "--set", "renderer.use=null"], tmp_path)
    assert render.returncode == 0, render.stderr
    assert "Traceback" not in render.stderr
