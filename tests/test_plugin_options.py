"""`mimika plugins --options`: every stage's options, generated from its Config."""

from __future__ import annotations

from mimika.pipeline.options import option_lines
from mimika.pipeline.stages import StageConfig


def test_options_come_from_the_config_with_types_defaults_and_docs(mimika) -> None:
    result = mimika("plugins", "--options", "video")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "renderer video (gl)"
    crf = lines.index("  crf: int = 20")
    assert "Constant quality" in lines[crf + 1]
    assert "  camera.distance: float = 0.75" in lines  # nested sections are spelt as profile keys


def test_every_stage_is_listed_and_an_unknown_name_is_one_line(mimika) -> None:
    listed = mimika("plugins", "--options")
    assert listed.returncode == 0, listed.stderr
    for header in ("synthesizer espeak (espeak)", "mapper visemes (visemes)", "audio wav (core)"):
        assert header in listed.stdout.splitlines()
    wrong = mimika("plugins", "--options", "vidoe")
    assert wrong.returncode == 2
    assert wrong.stderr.strip() == "mimika: error: --options: no stage named 'vidoe'"


def test_an_attribute_docstring_becomes_the_option_doc() -> None:
    class Config(StageConfig):
        speed: float = 1.5
        """How fast, in metres a second."""

    assert list(option_lines(Config)) == ["speed: float = 1.5", "    How fast, in metres a second."]
