"""Profiles: lookup, extends, --set, validation against each plugin's Config, one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from mimika.pipeline.api import StageConfig, hookimpl, validate_section
from mimika.pipeline.cli.catalog import check_live_sections
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.profile import list_profiles, load_profile

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def registry():
    return load_registry()


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "profiles").glob("*.yaml")))
def test_every_shipped_profile_validates(name, registry):
    profile = load_profile(name, registry)
    assert set(profile.stages) == {"synthesizer", "mapper", "animator", "renderer", "audio"}


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def test_extends_and_set_with_type_coercion(tmp_path, registry):
    write(tmp_path, "base.yaml", "synthesizer: {use: tone, pitch: 300}\nrenderer: {use: 'null', fps: 10}\n")
    child = write(tmp_path, "child.yaml", "extends: base.yaml\nrenderer: {fps: 20}\n")
    profile = load_profile(
        str(child), registry, ["renderer.fps=60", "synthesizer.chunk=512"], ["synthesizer", "renderer"]
    )
    assert profile.stages["renderer"].config.fps == 60.0
    assert profile.stages["synthesizer"].config.pitch == 300.0
    assert profile.stages["synthesizer"].config.chunk == 512


def test_changing_use_drops_the_parents_settings(tmp_path, registry):
    write(tmp_path, "base.yaml", "audio: {use: wav, path: x.wav}\n")
    child = write(tmp_path, "child.yaml", "extends: base.yaml\naudio: {use: 'null'}\n")
    assert load_profile(str(child), registry, sections=["audio"]).stages["audio"].use == "null"


@pytest.mark.parametrize(
    "yaml_text, overrides, message",
    [
        ("renderer: {use: 'null', fsp: 3}", [], "x.yaml: renderer.fsp: unknown key (did you mean 'fps'?)"),
        ("renderer: {use: nul}", [], "x.yaml: renderer.use: unknown renderer 'nul' (did you mean 'null'?)"),
        ("rendrer: {use: 'null'}", [], "x.yaml: rendrer: unknown section (did you mean 'renderer'?)"),
        (
            "renderer: {use: 'null', fps: -1}",
            [],
            "x.yaml: renderer.fps: input should be greater than or equal to 1",
        ),
        (
            "renderer: {use: 'null'}",
            ["renderer.fps=fast"],
            "--set: renderer.fps: input should be a valid number",
        ),
        ("renderer: {use: 'null'}", ["renderer"], "--set renderer: expected section.key=value"),
        ("renderer: [1, 2]", [], "x.yaml: renderer: must be a mapping"),
        ("renderer: {use: 'null'\n", [], "x.yaml:2: invalid YAML"),
        ("extends: x.yaml", [], "extend each other in a loop"),
    ],
)
def test_errors_name_file_and_key(tmp_path, registry, yaml_text, overrides, message):
    path = write(tmp_path, "x.yaml", yaml_text)
    with pytest.raises(ConfigError) as error:
        load_profile(str(path), registry, overrides, sections=["renderer"])
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_unknown_profile_name_lists_the_available(registry):
    with pytest.raises(ConfigError, match=r"unknown profile 'defualt' \(did you mean 'default'\?\)"):
        load_profile("defualt", registry)
    assert "default" in list_profiles() and "tone" in list_profiles()


def test_check_prints_the_one_line_error_and_exits_2(tmp_path, mimika):
    write(tmp_path, "x.yaml", "extends: tone\nrenderer: {use: 'null', sise: 3}\n")
    result = mimika("check", "x.yaml", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr == "mimika: error: x.yaml: renderer.sise: unknown key\n"
    assert "Traceback" not in result.stderr
    result = mimika("check", "tone", "--set", "renderer.use=vidoe")
    assert result.returncode == 2 and "unknown renderer 'vidoe' (did you mean 'video'?)" in result.stderr


def test_check_passes_a_good_profile(mimika):
    result = mimika("check", "tone")
    assert result.returncode == 0, result.stderr
    assert "ok (synthesizer tone, mapper open, animator triangle, renderer null, audio wav)" in result.stdout


class GreeterPlugin:
    """A third-party plugin, defined here, that owns a profile section of its own."""

    class Config(StageConfig):
        greeting: str = "hello"
        repeat: int = 1

    @staticmethod
    @hookimpl
    def mimika_section_checks(register):
        def check(profile, registry):
            validate_section(
                GreeterPlugin.Config, profile.section("greeter"), f"{profile.origin('greeter')}: greeter"
            )

        register("greeter", check)


def test_a_plugin_owns_its_section_and_it_validates_as_the_builtin_ones(tmp_path):
    path = write(tmp_path, "greet.yaml", "extends: default\ngreeter: {greeting: hi, repeat: 2}\n")
    with pytest.raises(ConfigError, match=r"greet.yaml: greeter: unknown section"):
        load_profile(str(path), load_registry())  # without the plugin, no such section
    registry = load_registry(extra_plugins=[("greeter", GreeterPlugin)])
    profile = load_profile(str(path), registry)
    assert profile.section("greeter") == {"greeting": "hi", "repeat": 2}
    check_live_sections(profile, registry)
    wrong = write(tmp_path, "wrong.yaml", "extends: default\ngreeter: {greting: hi}\n")
    with pytest.raises(
        ConfigError, match=r"wrong.yaml: greeter.greting: unknown key \(did you mean 'greeting'\?\)"
    ):
        check_live_sections(load_profile(str(wrong), registry), registry)
    overridden = load_profile(str(path), registry, ["greeter.repeat=3"])
    assert overridden.section("greeter")["repeat"] == 3


def test_a_stage_section_without_use_names_the_plugins_to_choose_from(tmp_path, registry):
    path = write(tmp_path, "bare.yaml", "synthesizer: {voice: en-us}\n")
    with pytest.raises(
        ConfigError,
        match=r"bare.yaml: synthesizer.use: missing: name the synthesizer plugin \(installed: .*espeak",
    ):
        load_profile(str(path), registry)
