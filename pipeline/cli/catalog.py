"""The commands that look without rendering: `plugins`, `profiles`, `check`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import click

from ..errors import ConfigError
from .inputs import set_option

if TYPE_CHECKING:
    from ..plugins import Registry
    from ..profile import Profile


@click.command()
@click.option(
    "--options",
    "options_of",
    is_flag=False,
    flag_value="",
    default=None,
    metavar="[NAME]",
    help="Print each stage's options (or only stage NAME's) with types, defaults and docs.",
)
def plugins(options_of):
    """Each plugin, where it came from, and what it registers."""
    from ..plugins import command_registry

    registry = command_registry()
    if options_of is not None:
        from ..options import describe_stages

        lines = list(describe_stages(registry, options_of or None))
        if not lines:
            raise ConfigError(f"--options: no stage named '{options_of}'")
        click.echo("\n".join(lines))
        return
    registry.load_all()  # what a run would fail to import shows here, not only then
    provided: dict[str, list[str]] = {}
    for kind, items in registry.items.items():
        for name, registration in items.items():
            provided.setdefault(registration.plugin, []).append(f"{kind} {name}")
    for info in sorted(registry.plugins, key=lambda p: p.name):
        status = (
            f"FAILED: {info.error}" if info.error else ", ".join(sorted(provided.get(info.name, []))) or "-"
        )
        if info.needs:
            status = f"NOT INSTALLED ({info.needs}): {status}"
        click.echo(f"{info.name:<12} {info.source:<16} {info.module:<28} {status}")


@click.command()
def profiles():
    """The profiles found by name (profiles/ and MIMIKA_PROFILE_PATH)."""
    from ..profile import list_profiles, read_profile_file

    for name, path in list_profiles().items():
        description = read_profile_file(path).get("description", "")
        click.echo(f"{name:<20} {description}")


@click.command()
@click.argument("profile")
@set_option
def check(profile, overrides):
    """Validate PROFILE (name or path) against the installed plugins."""
    from ..plugins import command_registry
    from ..profile import load_profile

    registry = command_registry()
    loaded = load_profile(profile, registry, overrides)
    check_live_sections(loaded, registry)
    chosen = ", ".join(f"{section} {spec.use}" for section, spec in loaded.stages.items())
    click.echo(f"{loaded.path}: ok ({chosen})")


def check_live_sections(loaded: Profile, registry: Registry) -> None:
    """What serve and chat check beyond the stages, checked the same way: the live driver's
    `live:` section here, and each section a plugin registered a check for (the assistant's
    `responder:` and `serve:`)."""
    from ..live.config import LiveConfig
    from ..profile import validate_section

    validate_section(LiveConfig, loaded.section("live"), f"{loaded.origin('live')}: live")
    for section, registration in sorted(registry.items["section_check"].items()):
        if loaded.section(section):
            registration.factory(loaded, registry)
