"""`mimika plugins --options`: every stage's options, generated from its Config."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import PurePath

from pydantic import BaseModel, ValidationError

from mimika.pipeline.options import describe_stages, option_lines
from mimika.pipeline.plugins import load_registry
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


UNSET = object()


def config_defaults(
    config: type[BaseModel], instance: BaseModel, prefix: str = ""
) -> Iterator[tuple[str, str]]:
    """Each option of `instance` (flattened to profile keys) with its value as the listing spells
    it, or "(required)" where the field has no value: a field model_construct leaves unset."""
    for name, info in config.model_fields.items():
        key = f"{prefix}{name}"
        annotation = info.annotation
        value = instance.__dict__.get(name, UNSET)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            if value is UNSET:  # a required section: its own fields' defaults
                yield from config_defaults(annotation, annotation.model_construct(), f"{key}.")
                continue
            if isinstance(value, BaseModel):
                yield from config_defaults(annotation, value, f"{key}.")
                continue
        if value is UNSET:
            yield key, "(required)"
        else:
            yield key, repr(str(value)) if isinstance(value, PurePath) else repr(value)


def test_every_stage_lists_the_defaults_its_config_has() -> None:
    registry = load_registry()
    listed: dict[str, dict[str, str]] = {}
    header = ""
    for line in describe_stages(registry):
        if not line.startswith(" "):
            header = line
            listed[header] = {}
        elif not line.startswith("   ") and line != "  (no options)":
            key, _, rest = line.strip().partition(": ")
            listed[header][key] = rest
    checked, wrong = 0, []
    for kind, items in registry.items.items():
        for name, registration in items.items():
            config = getattr(registration.factory, "Config", None)
            if not (isinstance(config, type) and issubclass(config, BaseModel)):
                continue
            try:
                instance = config()
            except ValidationError:  # required options: the defaults of the rest, unvalidated
                instance = config.model_construct()
            expected = dict(config_defaults(config, instance))
            options = listed[f"{kind} {name} ({registration.plugin})"]
            assert list(options) == list(expected), f"{kind} {name}"
            wrong += [
                f"{kind} {name}: {key}: {options[key]} (Config(): {default})"
                for key, default in expected.items()
                if not options[key].endswith(f" = {default}")
            ]
            checked += 1
    assert not wrong, "\n".join(wrong)
    assert checked >= 20  # every built-in stage with options
    video = listed["renderer video (gl)"]  # a nested section's defaults are its parent's value
    assert video["lights.key.direction"] == "tuple[float, float, float] = (0.55, 0.6, 0.8)"
    assert video["lights.fill.intensity"] == "float = 0.35"
    assert listed["synthesizer recording (align)"]["path"] == "str = (required)"
