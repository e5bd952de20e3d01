"""`mimika --help` loads no heavy module: plugin commands are LazyCommands, imported on use."""

from __future__ import annotations

import os
import subprocess
import sys

import click

from mimika.pipeline.cli.group import cli
from mimika.pipeline.cli.lazy import LazyCommand

HEAVY = ("numpy", "pydantic", "moderngl", "av", "sounddevice", "websockets", "yaml")


def test_help_imports_no_heavy_module() -> None:
    code = (
        "import sys\n"
        "sys.argv = ['mimika', '--help']\n"
        "from mimika.pipeline.cli import main\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    # without tests/testdist on the path: its third-party plugin imports stages at load, as it may
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert "Commands:" in result.stdout and "snapshot" in result.stdout
    assert result.stdout.splitlines()[-1] == "[]", result.stdout.splitlines()[-1]


def test_each_lazy_command_lists_its_own_short_help() -> None:
    cli.list_commands(click.Context(cli))  # loads the plugins, which add their commands
    lazy = [c for c in cli.commands.values() if isinstance(c, LazyCommand)]
    assert {"chat", "serve", "snapshot", "export", "voices"} <= {c.name for c in lazy}
    for command in lazy:
        real = command.load()
        assert isinstance(real, click.Command) and real.name == command.name
        assert command.get_short_help_str() == real.get_short_help_str(limit=1000), command.name


def test_a_lazy_command_runs_the_real_one(mimika) -> None:
    result = mimika("voices", "--language", "uk")
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[0].startswith("voice")
    assert any(line.startswith("uk") for line in result.stdout.splitlines()[1:])
    helped = mimika("export", "--help")
    assert helped.returncode == 0 and "Usage: mimika export" in helped.stdout
