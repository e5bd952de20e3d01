"""assistant plugin: the real-time talking assistant.

Responders (`echo`, `command`, `rules`, `openai`) answer a user's line; `mimika chat` speaks
the answers sentence by sentence; `mimika serve` drives the face over a WebSocket
JSON protocol (docs/protocol.md); `Assistant` is the Python API under both.
"""

from __future__ import annotations

from typing import Any

from mimika.pipeline.api import Deferred, Register, RegisterSectionCheck, hookimpl


@hookimpl
def mimika_responders(register: Register) -> None:
    register("echo", Deferred(f"{__name__}.responders:EchoResponder"))
    register("command", Deferred(f"{__name__}.command:CommandResponder"))
    register("rules", Deferred(f"{__name__}.rules:RulesResponder"))
    register("openai", Deferred(f"{__name__}.openai_responder:OpenAIResponder"))


@hookimpl
def mimika_section_checks(register: RegisterSectionCheck) -> None:
    register("responder", Deferred(f"{__name__}.commands:check_responder_section"))
    register("serve", Deferred(f"{__name__}.commands:check_serve_section"))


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
