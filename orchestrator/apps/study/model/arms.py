"""Arms of a study (``arms:``): the same subjects, combinations and seeds run under two gain protocols.

- ``practised``: the paper's protocol: each combination practises its candidate gains and keeps one
  (``GAIN_RULE``); its trials are those of the same study without ``arms:``, key for key and byte for byte.
- ``fixed``: no practice; every combination runs its measured trials at a gain given per style and mapping
  (``gains:``), or at the gain the practised arm chose in one section (``from: off``), the same in both.

Arms need ``pairing: sections``, and a trial's seed leaves the arm out: every arm's LISA-on trial meets the target
and noise of its LISA-off trial, and of the other arm's trial of the same index. With one gain in both sections
the fixed arm's LISA on - off differences are the spring's alone, not the spring's and a re-chosen gain's
(``ARMS_RULE``). Each arm is a study of its own (``Study.at_arm``), run into ``<out>/<arm>/``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

ARMS = ("practised", "fixed")
"""The arms a study file may hold, in the order they run (a fixed arm ``from`` a section reads the practised
arm's choices)."""

ARMS_RULE = (
    "Each arm runs the same subjects, combinations and measured-trial seeds (a trial's seed leaves the arm and the "
    "section out). The practised arm is the paper's protocol: each combination practises its candidate gains and "
    "keeps one. The fixed arm has no practice: {fixed}. Findings about LISA are judged within an arm, on the "
    "paired differences of its own LISA-on and LISA-off combinations."
)
"""How arms run, in words; the arms' report quotes it."""


@dataclass(frozen=True)
class Arm:
    """One arm of a study: its name, and for the fixed arm where its gains come from."""

    name: str
    gains: tuple[tuple[str, str, str, float], ...] = ()
    """Fixed arm, given gains: (style, mapping, test, gain) for every style, mapping and test the study uses."""
    source: str | None = None
    """Fixed arm ``from``: the section of the practised arm whose chosen gains it runs in both sections."""
    chosen: tuple[tuple[int, str, str, float], ...] = ()
    """Fixed arm ``from``, once the practised arm has chosen: (subject, mapping, test, gain)."""
    practised_out: str | None = None
    """Fixed arm ``from``: the practised arm's result folder (of the sweep, for a sweep: a point's is below it),
    where its choices are read (``runner.resolved_arm``); set by the arms' runner."""

    @property
    def practises(self) -> bool:
        return self.name == "practised"

    @property
    def key_prefix(self) -> str:
        """What the arm puts before a trial's key: nothing for the practised arm (its trials are the plain
        study's), ``fixed-`` for the fixed one."""
        return "" if self.practises else f"{self.name}-"

    def gain(self, subject: int, style: str, mapping: str, test: str) -> float | None:
        """The fixed arm's gain of a combination (None: the practised arm's choice is not known yet)."""
        table = {(s, m, t): g for s, m, t, g in self.gains} if self.source is None else \
            {(s, m, t): g for s, m, t, g in self.chosen}
        return table.get((style, mapping, test) if self.source is None else (subject, mapping, test))

    def describe(self) -> str:
        """The fixed arm's gains in words (for ``ARMS_RULE`` and the arm's report)."""
        if self.practises:
            return "each combination practises and keeps a gain"
        if self.source is not None:
            return (f"each combination runs, in both sections, the gain the practised arm chose with LISA "
                    f"{self.source}")
        by: dict[tuple[str, str], list[str]] = {}
        for style, mapping, test, gain in self.gains:
            by.setdefault((style, mapping), []).append(f"{test} {gain:g}")
        return "the gains are given: " + "; ".join(f"{s.upper()} {m.upper()} " + ", ".join(v)
                                                   for (s, m), v in by.items())


def given_gains(spec: dict[str, dict[str, Any]], tests: list[str]) -> tuple[tuple[str, str, str, float], ...]:
    """``fixed.gains`` (style -> mapping -> a gain, or test -> gain) as (style, mapping, test, gain) rows."""
    rows = []
    for style, by_mapping in spec.items():
        for mapping, value in by_mapping.items():
            for test in tests:
                gain = value.get(test) if isinstance(value, dict) else value
                if gain is not None:
                    rows.append((style, mapping, test, float(gain)))
    return tuple(rows)
