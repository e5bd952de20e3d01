"""Clean a language model's streamed reply into Mimika's marked text.

Models are asked for `[joy 60%]` markers, but they also write Markdown (`**bold**`,
`# heading`, backticks), stage directions (`*smiles*`, `[laughs]`), HTML or a reasoning
model's `<think>...</think>`. Any of that would be read aloud or refused by the marked-text
parser, so `MarkupCleaner` keeps the emotion markers it knows (`[joy 0.6]` becomes
`[joy 60%]`), drops the rest, and escapes what could be read as markup. It works on a
stream: a marker or tag cut between two tokens is held back until it closes.
"""

from __future__ import annotations

import re

from mimika.pipeline.api import canonical_emotion

_MARKER = re.compile(r"\s*([A-Za-z_]+)\s*(?:\s(\d+(?:\.\d+)?)\s*(%)?)?\s*")
_HIDDEN_TAGS = ("think", "thinking", "reasoning")
"""Tags whose content is the model's private reasoning: never spoken."""
MAX_HELD = 200
"""Characters a `[` or `<` may hold back; longer, it was no marker and is let through escaped."""


def marker_text(body: str) -> str | None:
    """`[body]` as a marker Mimika knows (normalized), or None to drop it."""
    match = _MARKER.fullmatch(body)
    if not match:
        return None
    emotion = canonical_emotion(match.group(1))
    if emotion is None:
        return None
    number = match.group(2)
    if number is None:
        return f"[{emotion}]"
    value = float(number)
    percent = value if match.group(3) or value > 1.0 else value * 100.0
    if not 0.0 <= percent <= 100.0:
        return f"[{emotion}]"
    return f"[{emotion} {percent:g}%]"


class MarkupCleaner:
    """Feed the model's pieces; get back marked text that is safe to parse and speak."""

    def __init__(self) -> None:
        self._held = ""
        self._hidden: str | None = None
        """The tag whose content is being skipped (inside <think>), or None."""

    def feed(self, piece: str) -> str:
        self._held += piece
        return self._drain(final=False)

    def flush(self) -> str:
        out = self._drain(final=True)
        self._held, self._hidden = "", None
        return out

    def _drain(self, final: bool) -> str:
        text, out, i = self._held, [], 0
        while i < len(text):
            if self._hidden is not None:
                close = re.compile(rf"</\s*{self._hidden}\s*>", re.IGNORECASE).search(text, i)
                if close is None:
                    # keep a tail that may be the start of the closing tag
                    keep = text.rfind("<", i)
                    i = keep if keep >= 0 and not final else len(text)
                    break
                i, self._hidden = close.end(), None
                continue
            char = text[i]
            if char in "[<":
                end = text.find("]" if char == "[" else ">", i)
                if end < 0:
                    if not final and len(text) - i <= MAX_HELD:
                        break  # the rest may come in the next piece
                    out.append("\\" + char)
                    i += 1
                    continue
                body = text[i + 1 : end]
                if char == "[":
                    out.append(marker_text(body) or "")
                else:
                    name = re.match(r"\s*/?\s*([A-Za-z]+)", body)
                    if name and name.group(1).lower() in _HIDDEN_TAGS and not body.lstrip().startswith("/"):
                        self._hidden = name.group(1)
                i = end + 1
                continue
            if char == "\\":
                out.append("\\\\")
            elif char in "*_`#~|":
                pass  # Markdown emphasis, code, headings, tables: not to be read aloud
            else:
                out.append(char)
            i += 1
        self._held = text[i:]
        return "".join(out)
