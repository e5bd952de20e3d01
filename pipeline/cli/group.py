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


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More logging (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
@click.version_option(package_name="mimika")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool) -> None:
    """Text with emotion markers in, a talking NURBS head in sync with the speech out."""
    level = (
        logging.ERROR
        if quiet
        else (logging.INFO, logging.DEBUG)[min(verbose, 1)]
        if verbose
        else logging.WARNING
    )
    logging.basicConfig(level=level, format="mimika: %(message)s", force=True)
    ctx.obj = {"quiet": quiet}


for _command in (render, record, plugins, profiles, check, say):
    cli.add_command(_command)


def _add_plugin_commands() -> None:
    from ..plugins import call_each_guarded, make_plugin_manager

    try:
        pm, _ = make_plugin_manager()
        call_each_guarded(pm, "mimika_commands", cli=cli)
    except MimikaError as exc:
        click.echo(f"mimika: error: {one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)


def main() -> None:
    _add_plugin_commands()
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
