"""The plugin example in the README works as printed: registered like a third-party plugin."""

from __future__ import annotations

import re
import types

from conftest import ROOT

from mimika.pipeline.plugins import load_registry
from mimika.pipeline.runner import build_pipeline, run_offline
from mimika.pipeline.text import parse_marked_text


def readme_plugin() -> types.ModuleType:
    readme = (ROOT / "README.md").read_text()
    source = re.search(r"```python\n(# my_plugin\.py.*?)```", readme, re.S).group(1)
    module = types.ModuleType("my_plugin")
    exec(compile(source, "README.md", "exec"), module.__dict__)
    return module


def test_the_readme_renderer_plugin_runs_in_a_pipeline(tmp_path, capsys):
    registry = load_registry(extra_plugins=[("my", readme_plugin())])
    assert registry.get("renderer", "printer").plugin == "my"
    overrides = ["renderer.use=printer", "renderer.every=5", f"audio.path={tmp_path / 'x.wav'}"]
    pipeline = build_pipeline("tone", overrides, registry)
    try:
        result = run_offline(pipeline, parse_marked_text("Hello there"))
    finally:
        pipeline.close()
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == result.frames // 5 and printed[0].endswith("3 vertices")
