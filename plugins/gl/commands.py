"""`mimika snapshot`: the contact sheet of the profile's animator."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import click

from mimika.pipeline.api import BuildContext, command_registry, load_profile

if TYPE_CHECKING:
    from mimika.pipeline.api import Animator

from .camera import CameraConfig, ViewConfig


@click.command("snapshot")
@click.option(
    "-o", "--output", type=click.Path(path_type=Path), default=Path("contact-sheet.png"), show_default=True
)
@click.option("--profile", "-p", default="default", show_default=True, help="Profile whose animator to draw.")
@click.option(
    "--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="Override a profile key."
)
@click.option(
    "--tile", type=click.IntRange(64, 1024), default=256, show_default=True, help="Tile side in pixels."
)
@click.option("--columns", type=click.IntRange(1, 32), default=6, show_default=True)
@click.option("--distance", type=click.FloatRange(min=0.05), default=0.66, show_default=True)
@click.option("--height", type=float, default=-0.025, show_default=True, help="Camera target height (y).")
@click.option("--pitch", type=float, default=0.0, show_default=True, help="Camera pitch in degrees.")
@click.option(
    "--yaw", "three_quarter", type=float, default=35.0, show_default=True, help="Three-quarter yaw."
)
def snapshot(output, profile, overrides, tile, columns, distance, height, pitch, three_quarter) -> None:
    """Contact sheet PNG: neutral front and 3/4, every viseme, every emotion at 100%, labelled."""
    from .contact import standard_poses, write_contact_sheet

    registry = command_registry()
    spec = load_profile(profile, registry, list(overrides), sections=["animator"]).stages["animator"]
    # the animator section's factory was registered through mimika_animators
    animator = cast("Animator[Any]", spec.factory(spec.config, BuildContext(registry=registry)))
    view = ViewConfig(camera=CameraConfig(distance=distance, pitch=pitch, target=(0.0, height, 0.0)))
    try:
        path = write_contact_sheet(
            animator, output, poses=standard_poses(three_quarter), tile=tile, columns=columns, view=view
        )
    finally:
        animator.close()
    click.echo(f"wrote {path}")
