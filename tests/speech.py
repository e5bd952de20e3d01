"""What the listening tests and tools/bench_listen.py hear: sentences, and how wrong a transcript is."""

from __future__ import annotations

SENTENCES = [
    "The weather is lovely today.", "Please open the window.", "I would like a cup of tea.",
    "What time is it now?", "The train leaves at noon.", "My brother lives in the city.",
    "Can you help me with this?", "We walked along the river.", "The children are playing outside.",
    "She bought a new red car.", "Turn off the lights please.", "The book is on the table.",
    "How much does it cost?", "I am going to the market.", "He reads the newspaper every morning.",
    "The dog is sleeping by the door.", "Where did you put my keys?", "It is very cold in winter.",
    "Let us meet again tomorrow.", "Thank you for your kind help.",
]  # fmt: skip
"""20 everyday sentences for word error rates (spoken by espeak or Piper)."""


def word_errors(reference: list[str], hypothesis: list[str]) -> int:
    """Word edit distance: substitutions, insertions and deletions."""
    row = list(range(len(hypothesis) + 1))
    for i, word in enumerate(reference, 1):
        new = [i]
        for j, other in enumerate(hypothesis, 1):
            new.append(min(row[j] + 1, new[j - 1] + 1, row[j - 1] + (word != other)))
        row = new
    return row[-1]
