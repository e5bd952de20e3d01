"""The package builds cleanly, and nothing shipped names a folder of the machine it was made on."""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import budgets
import pytest
from ci import missing

pytestmark = budgets.BUILD

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("README.md", "pyproject.toml", "Makefile", "docs", "pipeline", "plugins", "profiles", "tools")
TEXT_SUFFIXES = {".md", ".py", ".toml", ".yaml", ".yml", ".txt", ".sh", ".glsl", ""}
MACHINE_PATH = re.compile(r"(?<![\w.~])/(?:" + "|".join(["work", "home", "root", "tmp"]) + r")/")
SYSTEM_PATHS = ("/tmp/.X11-unix/",)
"""Paths every Linux machine has (the X server's sockets), not this one's."""


def shipped_files() -> list[Path]:
    files: list[Path] = []
    for name in SHIPPED:
        path = ROOT / name
        candidates = [path] if path.is_file() else sorted(path.rglob("*"))
        files += [
            p
            for p in candidates
            if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts
        ]
    return files


def test_no_shipped_file_names_an_absolute_machine_path():
    found = []
    for path in shipped_files():
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            cleaned = line
            for allowed in SYSTEM_PATHS:
                cleaned = cleaned.replace(allowed, "")
            if MACHINE_PATH.search(cleaned):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert found == []


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> tuple[list[str], str]:
    """The built wheel's file names, and what pip said while it built it."""
    folder = tmp_path_factory.mktemp("wheel")
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(folder), str(ROOT)],
        capture_output=True, text=True, timeout=600, cwd=folder,
    )  # fmt: skip
    output = build.stdout + build.stderr
    if build.returncode != 0:
        missing(f"pip cannot build here (no package index?): {output[-3000:]}")
    with zipfile.ZipFile(next(folder.glob("mimika-*.whl"))) as built:
        return built.namelist(), output


def test_the_wheel_builds_without_warnings(wheel):
    names, output = wheel
    warnings = [line.strip() for line in output.splitlines() if "warn" in line.lower()]
    assert warnings == []
    assert "mimika/plugins/nurbs/models/head.npz" in names
    assert "mimika/profiles/default.yaml" in names


def test_the_wheel_installs_one_import_name_mimika(wheel):
    """Nothing but mimika/ and its .dist-info: a generic top-level name (pipeline, plugins)
    would overwrite another distribution's files, or be overwritten by them."""
    tops = {name.split("/")[0] for name in wheel[0]}
    assert {top for top in tops if not top.endswith(".dist-info")} == {"mimika"}


def test_every_package_of_the_tree_is_listed_for_the_wheel():
    """The wheel holds only the packages pyproject.toml names: a new folder left off the list
    works in a checkout and is missing when installed (pipeline/cli once was)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(["mimika", *init.parent.relative_to(ROOT).parts])
        for top in ("pipeline", "plugins", "profiles")
        for init in (ROOT / top).rglob("__init__.py")
    }
    assert found <= listed, sorted(found - listed)
