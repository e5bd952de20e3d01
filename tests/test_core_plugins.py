"""Plugin loading through real entry points: a test distribution, a broken plugin, duplicates."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from conftest import run_mimika

from mimika.pipeline.errors import PluginError
from mimika.pipeline.plugins import build_registry, load_registry, make_plugin_manager


def make_distribution(root: Path, dist: str, plugin: str, source: str) -> None:
    """A minimal installed distribution: dist-info with entry points, and its module."""
    info = root / f"{dist}-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[mimika]\n{plugin} = {dist}_mod\n")
    (root / f"{dist}_mod.py").write_text(source)


@pytest.fixture
def site(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in [n for n in sys.modules if n.endswith("_mod")]:
        del sys.modules[name]


def test_builtins_and_third_party_come_through_entry_points():
    registry = load_registry()
    plugins = {info.name: info for info in registry.plugins}
    assert plugins["core"].source.startswith("mimika ")
    assert plugins["testplugin"].source == "mimika-testplugin 0.1"
    assert registry.get("renderer", "null").plugin == "core"
    assert registry.get("synthesizer", "tone").plugin == "testplugin"


def test_broken_plugin_is_reported_and_skipped(site, caplog):
    make_distribution(site, "brokenpkg", "broken", "raise RuntimeError('boom')\n")
    registry = load_registry()
    broken = next(info for info in registry.plugins if info.name == "broken")
    assert broken.error == "boom"
    assert "plugin 'broken' (brokenpkg 1.0) failed to import" in caplog.text
    assert registry.get("renderer", "null")  # the others still loaded


def test_broken_plugin_is_fatal_when_strict(site, monkeypatch):
    make_distribution(site, "brokenpkg", "broken", "import does_not_exist\n")
    monkeypatch.setenv("MIMIKA_STRICT_PLUGINS", "1")
    with pytest.raises(PluginError, match=r"plugin 'broken'.*failed to import.*does_not_exist"):
        make_plugin_manager()


def test_mimika_plugins_limits_what_loads(monkeypatch):
    monkeypatch.setenv("MIMIKA_PLUGINS", "core")
    registry = load_registry()
    assert [info.name for info in registry.plugins] == ["core"]
    assert registry.names("synthesizer") == ["replay"]


def test_two_plugins_with_one_name_is_an_error_naming_both(site):
    source = (
        "from mimika.pipeline.hookspecs import hookimpl\n"
        "from mimika.plugins.core.null_renderer import NullRenderer\n"
        "@hookimpl\ndef mimika_renderers(register):\n    register('null', NullRenderer)\n"
    )
    make_distribution(site, "clashpkg", "clash", source)
    with pytest.raises(
        PluginError, match=r"plugins '(core|clash)' and '(core|clash)' both register a renderer named 'null'"
    ):
        load_registry()


def test_unknown_name_suggests_and_lists():
    registry = load_registry()
    with pytest.raises(
        PluginError, match=r"unknown renderer 'nul' \(did you mean 'null'\?\) \(installed: .*null"
    ):
        registry.get("renderer", "nul")


def test_each_manager_is_fresh():
    first, _ = make_plugin_manager()
    second, _ = make_plugin_manager()
    assert first is not second
    assert build_registry(first).names("audio") == build_registry(second).names("audio")


@pytest.mark.parametrize("command", [["plugins"], ["render", "Hi.", "--profile", "tone", "-o", "hi.wav"]])
def test_a_command_loads_plugins_once_and_warns_once_with_the_prefix(site, command):
    make_distribution(site, "brokenpkg", "broken", "raise RuntimeError('boom')\n")
    pythonpath = os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])
    done = run_mimika(*command, cwd=site, env={"PYTHONPATH": pythonpath})
    warnings = [line for line in done.stderr.splitlines() if "failed to import" in line]
    assert warnings == [
        "mimika: plugin 'broken' (brokenpkg 1.0) failed to import: RuntimeError: boom; skipped"
    ]
    quiet = run_mimika("-q", *command, cwd=site, env={"PYTHONPATH": pythonpath})
    assert "failed to import" not in quiet.stderr


def test_hooks_are_called_through_pluggy_so_a_wrapper_wraps_them(site):
    """A third-party hookwrapper around mimika_renderers sees each plugin's call."""
    make_distribution(
        site, "wrapperpkg", "wrapper",
        "from mimika.pipeline.api import hookimpl\n"
        "SEEN = []\n"
        "@hookimpl(wrapper=True)\n"
        "def mimika_renderers(register):\n"
        "    SEEN.append('before')\n"
        "    return (yield)\n",
    )  # fmt: skip
    registry = load_registry()
    import wrapperpkg_mod

    assert registry.get("renderer", "null").plugin == "core"
    assert len(wrapperpkg_mod.SEEN) == len({r.plugin for r in registry.items["renderer"].values()})


DEFERRING = """
from mimika.pipeline.api import Deferred, hookimpl

@hookimpl
def mimika_renderers(register):
    register("later", Deferred("lazy_stage_mod:Stage"))
    register("missing", Deferred("lazy_missing_mod:Stage"))
"""


def test_a_deferred_factory_is_imported_on_first_use_and_a_bad_one_names_its_plugin(site):
    make_distribution(site, "deferring", "deferring", DEFERRING)
    (site / "lazy_stage_mod.py").write_text("class Stage:\n    pass\n")
    registry = load_registry()
    assert "lazy_stage_mod" not in sys.modules  # registered, not imported
    assert registry.get("renderer", "later").factory.__name__ == "Stage"
    assert "lazy_stage_mod" in sys.modules
    with pytest.raises(PluginError) as failed:
        _ = registry.get("renderer", "missing").factory
    message = str(failed.value)
    assert "renderer 'missing' (plugin 'deferring')" in message and "lazy_missing_mod" in message
    assert "\n" not in message
