"""Viseme sequences compared as the lip-sync and alignment benchmarks compare them."""

from __future__ import annotations


def collapse(seq: list[str]) -> list[str]:
    """Runs of one viseme as one, silence dropped: the shapes a viewer sees change."""
    out: list[str] = []
    for v in seq:
        if v != "sil" and (not out or out[-1] != v):
            out.append(v)
    return out


def edit_distance(a: list[str], b: list[str]) -> int:
    """Levenshtein distance from `a` (the reference) to `b`."""
    row = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        prev, row[0] = row[0], i
        for j, y in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (x != y))
    return row[-1]
