"""Writes viseme keys incrementally: segments arrive, keys go out once their context is known.

A FaceTrack takes keys in time order only, and coarticulation at time t depends on
segments up to `reach` seconds later. So segments wait in `pending` until the one
after them is known (then whether a schwa sits between consonants is known: "frozen"),
and keys are written up to the point no future segment can still influence.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mimika.pipeline.api import VISEMES, FaceTrack

from .coarticulation import (
    MIN_SHOWN,
    RAMP,
    VOWELS,
    Dominance,
    Segment,
    closure_windows,
    constrain,
    dominance_table,
    dominance_weights,
    is_consonant,
    join_equal,
    linear_weights,
    reach,
    shown_span,
    simplify,
)
from .loudness import FRAME, Loudness

GAP = 0.03
"""A silence shorter than this between phonemes is closed up rather than shown."""
BATCH = 0.1
"""Keys are written in batches at least this long (s), except when an utterance ends."""
TOLERANCE = 1e-3
"""Keys are dropped where linear interpolation of the rest stays this close."""
GLIDE_FIRST = 0.6
"""Share of a glide's (diphthong's) time its first shape gets."""
GLIDE_MIN = 0.06
"""A glide shorter than this shows its first shape only (fast speech: "My" at 230 wpm)."""
SHOWN = 0.5
"""A viseme at this weight shows on the face (the lip-sync bench's `visible`)."""
STOP_DROP_DB = 12.0
"""A stop's closure: the audio before its release this far below the loudest of the
segment before it."""
STOP_REACH = 0.12
STOP_HOLD = 0.06
"""A stop's shape starts at most this long before its release (its closure, never a pause)."""
MIN_KEPT = 0.01
"""The segment before a stop keeps at least this long of its own (a vowel, MIN_SHOWN)."""


@dataclass
class Voicing:
    """How the voice's level scales the open visemes (VisemeMapper.Config.loudness)."""

    per_db: float
    reference_db: float
    loudness: Loudness = field(default_factory=Loudness)

    def apply(self, weights: np.ndarray, times: np.ndarray, lead: float, table: dict[str, Dominance]) -> None:
        """Scale, in place, each viseme with bounds by the level of the sound it shapes
        (heard `lead` later); where no audio was heard the visemes stay as they are. A soft
        voice never takes a shape below SHOWN that reached it (a fast, quiet vowel)."""
        levels = self.loudness.levels_db(times + lead)
        gain = np.where(np.isnan(levels), 1.0, 1.0 + self.per_db * (levels - self.reference_db))
        for k, name in enumerate(VISEMES):
            bounds = table[name]
            if bounds.quiet < 1.0 or bounds.loud > 1.0:
                column = weights[:, k]
                scaled = column * np.clip(gain, bounds.quiet, bounds.loud)
                weights[:, k] = np.maximum(scaled, np.minimum(column, SHOWN))


def split_glide(visemes: tuple[str, ...], start: float, end: float) -> list[tuple[str, float, float]]:
    """A phoneme's visemes with their share of its time (a glide's first part gets GLIDE_FIRST)."""
    n = len(visemes)
    if n == 0:
        return []
    if n > 1 and end - start < GLIDE_MIN:  # too fast to glide: its nucleus shows, whole
        return [(visemes[0], start, end)]
    shares = [1.0] if n == 1 else [GLIDE_FIRST] + [(1 - GLIDE_FIRST) / (n - 1)] * (n - 1)
    out, t = [], start
    for i, (viseme, share) in enumerate(zip(visemes, shares, strict=True)):
        t_next = end if i == n - 1 else t + share * (end - start)
        out.append((viseme, t, t_next))
        t = t_next
    return out


class VisemeStream:
    def __init__(
        self,
        track: FaceTrack,
        mode: Literal["linear", "dominance"],
        anticipation: float,
        release: float,
        lead: float,
        closure: float,
        closure_time: float,
        step: float,
        transition: float,
        table: dict[str, Dominance] | None = None,
        voicing: Voicing | None = None,
    ) -> None:
        self.track = track
        self.voicing = voicing
        self.mode = mode
        self.anticipation = anticipation
        self.release = release
        self.lead = lead
        self.closure = closure
        self.closure_time = closure_time
        self.step = step
        self.transition = transition
        self.table = table or dominance_table()
        extras = [d.lead for d in self.table.values()]
        self.most_lead, self.least_lead = lead + max(0.0, *extras), lead + min(0.0, *extras)
        """The mapper's lead with each viseme's own (dominance.yaml `lead`): its range."""
        self.reach = reach(anticipation, release) if mode == "dominance" else 0.5 * transition
        self._frozen: list[Segment] = []
        self._pending: list[Segment] = []
        self._last_end = 0.0
        self._last_event_start = 0.0
        """Where the last phoneme's event started (a stop's segment starts before it)."""
        self._written = -math.inf
        """Keys are written for times up to and including this."""
        self._held = np.zeros(len(VISEMES))
        """Value of each channel's last key."""
        self._skipped = np.zeros(len(VISEMES), dtype=bool)
        """Channels that got no key in the last batch (they held their value)."""
        self._started = False

    @property
    def written_until(self) -> float:
        return self._written

    @property
    def last_end(self) -> float:
        return self._last_end

    def add(self, visemes: tuple[str, ...], start: float, end: float, kind: str = "") -> None:
        """One phoneme's visemes (a glide's several, a modifier's none) over [start, end];
        `kind` "h" or "schwa" marks a phoneme that may take its neighbours' shape."""
        floor = self._written + self.most_lead if self._written > -math.inf else 0.0
        start = max(start, self._last_end, floor)
        if end <= start:
            return
        gap = start - self._last_end
        if gap > 0:
            if gap < GAP and self._pending:
                self._pending[-1].end = start
            else:
                self._pending.append(Segment("sil", self._last_end, start))
        event_start = start
        if kind == "stop":
            start = self._closure_start(start, floor)
        if not visemes:
            if self._pending and self._pending[-1].end == start:
                self._pending[-1].end = end
            else:
                self._pending.append(Segment("sil", start, end))
        else:
            self._weaken_schwa(visemes[0], start)
            earliest = max(self._written, 0.0)
            for part, (viseme, a, b) in enumerate(split_glide(visemes, start, end)):
                self._pending.append(
                    Segment(viseme, a, b, kind, weak=kind == "h", earliest=earliest, offglide=part > 0)
                )
        self._last_end = end
        self._last_event_start = event_start

    def _closure_start(self, release: float, floor: float) -> float:
        """Where a stop's shape starts: its closure, the quiet the heard audio falls into
        before the release its event marks, taken from the segment before it."""
        if self.voicing is None or not self._pending or self._pending[-1].end != release:
            return release
        before = self._pending[-1]
        # against the loudest of the phoneme before's own sound (from its event, not from
        # where its own closure began): after a quiet /v/, or a /d/'s voice bar, the closure
        # is the silence after it, not the /v/ as well
        reach = min(STOP_REACH, release - self._last_event_start - FRAME)  # its whole bins
        quiet = self.voicing.loudness.quiet_before(release, STOP_DROP_DB, reach)
        vowel = before.viseme in VOWELS and not before.offglide  # an offglide's time may close
        kept = min(before.duration, MIN_SHOWN) if vowel else MIN_KEPT
        start = max(release - min(quiet, STOP_HOLD), before.start + kept, floor)
        if start < release:
            before.end = start
            self._last_end = start
        return min(start, release)

    def _weaken_schwa(self, following: str, start: float) -> None:
        """The last segment, a schwa, is weak when it sits between consonants, `following` the next."""
        if not self._pending or self._pending[-1].kind != "schwa" or self._pending[-1].end != start:
            return
        before = [*self._frozen[-1:], *self._pending[:-1]]
        if before and before[-1].end == self._pending[-1].start:
            self._pending[-1].weak = is_consonant(before[-1].viseme) and is_consonant(following)

    def commit(self, horizon: float) -> None:
        """Freeze what `horizon` (the latest time any event has reached) settles, write keys."""
        self._settle(horizon, final=False)

    def flush(self, end_time: float) -> None:
        """The utterance is over: silence until `end_time`, freeze all, write all keys."""
        if end_time > self._last_end:
            self.add(("sil",), self._last_end, end_time)
        self._settle(math.inf, final=True)
        # past the last sound's tail every weight has settled on silence, which the track
        # holds; stopping there lets the next utterance anticipate its first sound
        sounding = [s.end for s in self._frozen if s.viseme != "sil"]
        settled = sounding[-1] - self.least_lead + self.reach + self.step if sounding else self._last_end
        self._write(min(max(self._last_end, end_time), settled))

    def _settle(self, horizon: float, final: bool) -> None:
        context = self._frozen[-1:]
        rest = join_equal(context + self._pending, frozen=len(context))[len(context) :]
        count = len(rest) if final else 0
        if not final:
            while count + 1 < len(rest) and rest[count + 1].end <= horizon:
                count += 1
        self._frozen.extend(rest[:count])
        self._pending = rest[count:]
        if self._frozen and not final:
            limit = self._frozen[-1].end - self.most_lead - self.reach
            if limit - self._written >= BATCH:
                self._write(limit)

    def _write(self, limit: float) -> None:
        start = self._written if self._written > -math.inf else -1e-9
        # times the track has forgotten are never drawn: a long silence (or a fresh track
        # after an interrupt) costs no weights from its start
        start = max(start, self.track.forgotten)
        if limit <= start or not self._frozen:
            return
        first = math.floor(start / self.step) + 1
        grid = np.arange(first, math.floor(limit / self.step + 1e-9) + 1) * self.step
        shifted = [self._shifted(s) for s in self._frozen]
        extra = []
        for w in closure_windows(shifted, self.closure_time):  # exact closed spans and ramp ends
            extra += [w.start - RAMP, w.start, w.segment.centre, w.end, w.end + RAMP]
        for s in shifted:  # the ends of each full floor: a 35 ms span, not the grid's 20 ms of it
            if not s.weak and s.viseme != "sil":
                extra += shown_span(s)
        if self.mode == "linear":
            for s in self._frozen:
                ramp = min(0.5 * self.transition, 0.5 * s.duration)
                lead = self.lead_of(s.viseme)
                extra += [s.start + ramp - lead, s.end - ramp - lead]
        extra.append(limit)
        extra_arr = np.asarray([t for t in extra if start < t <= limit])
        times = np.unique(np.concatenate((grid[grid > start], extra_arr)))
        if len(times) == 0:
            return
        shifted = [s for s in shifted if s.end + self.reach >= times[0] and s.start - self.reach <= times[-1]]
        if self.mode == "dominance":
            weights = dominance_weights(shifted, times, self.anticipation, self.release, self.table)
        else:
            weights = linear_weights(shifted, times, self.transition)
        weights = constrain(weights, shifted, times, self.closure, self.closure_time, self.table)
        if self.voicing is not None:
            self.voicing.apply(weights, times, self.lead, self.table)
        time_list = times.tolist()
        # a channel still at the value of its last key needs no key in this batch
        still = np.abs(weights - self._held).max(axis=0) <= TOLERANCE
        if limit >= self._last_end or not self._started:
            still[:] = False
        self._started = True
        for k, (name, column) in enumerate(zip(VISEMES, weights.T.tolist(), strict=True)):
            if still[k]:
                continue
            keep = simplify(time_list, column, TOLERANCE)
            key_times, key_values = [time_list[i] for i in keep], [column[i] for i in keep]
            if self._skipped[k]:  # it held its value through skipped batches: say until when
                key_times.insert(0, start)
                key_values.insert(0, float(self._held[k]))
            self.track.add_keys(name, key_times, key_values)
        self._held[~still] = weights[-1, ~still]
        self._skipped = still
        self._written = float(times[-1])
        if self.voicing is not None:
            self.voicing.loudness.forget_before(self._written + self.lead)
        self._prune()

    def lead_of(self, viseme: str) -> float:
        """How far the mouth leads a viseme's sound: the lead and the viseme's own."""
        return self.lead + self.table[viseme].lead

    def _shifted(self, segment: Segment) -> Segment:
        """The segment as the mouth shows it: earlier by its viseme's lead."""
        lead = self.lead_of(segment.viseme)
        return dataclasses.replace(segment, start=segment.start - lead, end=segment.end - lead)

    def _prune(self) -> None:
        """Drop frozen segments that can no longer shape any unwritten time (keep the last)."""
        cut = 0
        while (
            cut + 1 < len(self._frozen)
            and self._frozen[cut].end - self.least_lead + self.reach < self._written
        ):
            cut += 1
        if cut:
            del self._frozen[:cut]

    def segments(self) -> list[Segment]:
        """Frozen and pending segments still held (for tests and plots)."""
        return [*self._frozen, *self._pending]
