"""The `mimika` group: logging, the built-in and plugin commands, and one-line errors.

User mistakes end in one line on stderr and exit 2, never a traceback. Only click and the
error types load before a command runs, so `mimika --help` stays quick.
"""

from __future__ import annotations

import logging
import sys

import click

from ..errors import MimikaError, one_line
from ..signals import Terminated
from .catalog import check, plugins, profiles
from .offline import record, render
from .say import say

log = logging.getLogger("mimika")


def configure_logging(verbose: int = 0, quiet: bool = False) -> None:
    level = (
        logging.ERROR
        if quiet
        else (logging.INFO, logging.DEBUG)[min(verbose, 1)]
        if verbose
        else logging.WARNING
    )
    logging.basicConfig(level=level, format="mimika: %(message)s", force=True)


class PluginGroup(click.Group):
    """The group whose plugins load once per command, after -v/-q are parsed (so a broken
    plugin's warning prints once, with the prefix, or not at all under -q), and before the
    subcommand is looked up (plugins add commands)."""

    loaded = False

    def _load_plugins(self, ctx: click.Context) -> None:
        if self.loaded:
            return
        self.loaded = True
        from ..plugins import call_each_guarded, make_plugin_manager, use_for_command

        configure_logging(ctx.params.get("verbose") or 0, bool(ctx.params.get("quiet")))
        pm, infos = make_plugin_manager()
        use_for_command(pm, infos)
        call_each_guarded(pm, "mimika_commands", cli=self)

    def list_commands(self, ctx: click.Context) -> list[str]:
        self._load_plugins(ctx)
        return super().list_commands(ctx)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands:
            self._load_plugins(ctx)
        return super().get_command(ctx, cmd_name)


@click.group(cls=PluginGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More logging (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
@click.version_option(package_name="mimika")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool) -> None:
    """Text with emotion markers in, a talking NURBS head in sync with the speech out."""
    configure_logging(verbose, quiet)
    ctx.obj = {"quiet": quiet}


for _command in (render, record, plugins, profiles, check, say):
    cli.add_command(_command)


def main() -> None:
    try:
        cli.main(standalone_mode=False, prog_name="mimika")
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:  # click's name for Ctrl-C (and EOF at a prompt)
        click.echo("mimika: interrupted", err=True)
        sys.exit(130)
    except MimikaError as exc:
        click.echo(f"mimika: error: {one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("mimika: interrupted", err=True)
        sys.exit(130)
    except Terminated as exc:
        click.echo(f"mimika: {exc}", err=True)
        sys.exit(exc.exit_code)
