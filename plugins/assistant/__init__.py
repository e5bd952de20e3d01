"""assistant plugin: the real-time talking assistant.

Responders (`echo`, `command`, `rules`, `openai`) answer a user's line; `mimika chat` speaks
the answers sentence by sentence; `mimika serve` drives the face over a WebSocket
JSON protocol (docs/protocol.md); `Assistant` is the Python API under both.
"""

from __future__ import annotations

from typing import Any

from mimika.pipeline.api import Register, RegisterSectionCheck, hookimpl


@hookimpl
def mimika_responders(register: Register) -> None:
    from .command import CommandResponder
    from .openai_responder import OpenAIResponder
    from .responders import EchoResponder
    from .rules import RulesResponder

    register("echo", EchoResponder)
    register("command", CommandResponder)
    register("rules", RulesResponder)
    register("openai", OpenAIResponder)


@hookimpl
def mimika_section_checks(register: RegisterSectionCheck) -> None:
    from .commands import check_responder_section, check_serve_section

    register("responder", check_responder_section)
    register("serve", check_serve_section)


@hookimpl
def mimika_commands(cli: Any) -> None:
    from mimika.pipeline.api import LazyCommand

    cli.add_command(
        LazyCommand(
            "chat",
            "mimika.plugins.assistant.commands:chat",
            "Type a line; the face speaks the reply, sentence by sentence.",
        )
    )
    cli.add_command(
        LazyCommand(
            "serve",
            "mimika.plugins.assistant.commands:serve",
            "Drive the face over a WebSocket: JSON messages say, interrupt, emotion, and with a --responder also chat (docs/protocol.md).",
        )
    )


def __getattr__(name: str) -> Any:
    """`from mimika.plugins.assistant import Assistant` without loading the live driver at plugin load."""
    if name == "Assistant":
        from .assistant import Assistant

        return Assistant
    raise AttributeError(name)
