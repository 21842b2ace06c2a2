"""A study's analysis (paper sec. V, MODEL.md section 10): tables, findings, report (figures: ``figures``).

Per combination (subject, section, mapping, test), over its measured trials:

* a linear best fit of completion time against the target's position
  (position test) or velocity (velocity test), Fitts-style, over the trials
  the pilot completed (a timeout or fall has no completion time; it is counted
  under ``failures``);
* the normalised completion time: the fit at the middle of the paper's range
  (4 m, 3 m/s); the deviation: |fit(end of range) - fit(start of range)|;
* the mean and sample standard deviation of the per-trial max human tilt, the
  mean of the per-trial max normalised LISA force, over every trial that ran
  (not those that ended in an error);
* the means of the two trace metrics of the robot CoP under FB (share of time
  at its limit, reversals per second while slow).

Then the paper's qualitative findings, each checked against these numbers
and reported as they come out: the study is not tuned to match.
"""
from __future__ import annotations

import csv
import io
import math
import os
import statistics
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

from ..paper import FIT_X
from .model import gain_rule

if TYPE_CHECKING:
    from .model import GainChoice, Study, TrialSpec



# --- rows ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrialRow:
    """One line of trials.csv."""

    trial: str
    subject: int
    style: str
    lisa: str
    mapping: str
    test: str
    phase: str
    gain: float
    index: int
    target_distance: float
    target_speed: float | None
    outcome: str
    completion_time: float | None
    max_tilt_deg: float | None
    max_normalized_lisa_force: float | None
    cop_saturated_share: float | None
    slow_cop_reversal_rate: float | None
    seed: int

    @property
    def combination(self) -> tuple[int, str, str, str]:
        return self.subject, self.lisa, self.mapping, self.test

    @property
    def x(self) -> float | None:
        return getattr(self, FIT_X[self.test][0])


def trial_row(spec: "TrialSpec", record: dict[str, Any]) -> TrialRow:
    s = record["summary"]
    experiment = s["resolved_scenario"]["experiment"]
    c = spec.combination
    return TrialRow(spec.key, c.subject, spec.style, c.lisa, c.mapping, c.test, spec.phase,
                    float(experiment["gain"]), spec.index, experiment["target"]["distance"],
                    experiment["target"].get("speed"), s["outcome"], s["completion_time"], s["max_tilt_deg"],
                    s["max_normalized_lisa_force"], record["trace_metrics"]["cop_saturated_share"],
                    record["trace_metrics"]["slow_cop_reversal_rate"], int(s["seed"]))


@dataclass(frozen=True)
class _Combination:
    """The columns that name a subject's combination, first in combinations.csv and practice.csv."""

    subject: int
    style: str
    lisa: str
    mapping: str
    test: str

    @property
    def combination(self) -> tuple[int, str, str, str]:
        return self.subject, self.lisa, self.mapping, self.test


@dataclass(frozen=True)
class CombinationRow(_Combination):
    """One line of combinations.csv."""

    gain: float
    gain_comfortable: bool | None
    trials: int
    completed: int
    failures: int
    slope: float | None
    intercept: float | None
    normalized_completion_time: float | None
    deviation: float | None
    max_tilt_mean: float | None
    max_tilt_std: float | None
    max_force_mean: float | None
    cop_saturated_share_mean: float | None
    slow_cop_reversal_rate_mean: float | None


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)          # the shortest text that reads back to the same double
    return str(value)


def write_csv(path: Path, rows: Sequence[Any], kind: type) -> None:
    """Rows of a dataclass as CSV, floats with repr; written to .part and moved into place."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = [f.name for f in fields(kind)]
    w.writerow(names)
    for row in rows:
        w.writerow([_text(getattr(row, n)) for n in names])
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(buf.getvalue(), encoding="ascii")
    os.replace(tmp, path)


def read_csv(path: Path, kind: type) -> list[Any]:
    """Rows written by ``write_csv`` back as dataclasses (types from the annotations)."""
    conv: dict[str, Callable[[str], Any]] = {}
    for f in fields(kind):
        t = str(f.type)
        base = float if "float" in t else int if "int" in t else (lambda v: v == "True") if "bool" in t else str
        conv[f.name] = (lambda b: lambda v: None if v == "" else b(v))(base) if "None" in t else base
    with open(path, encoding="ascii", newline="") as fh:
        return [kind(**{k: conv[k](v) for k, v in row.items()}) for row in csv.DictReader(fh)]


# --- the paper's metrics -----------------------------------------------------------------------
def linear_fit(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float] | None:
    """Least-squares (slope, intercept) of ys on xs; None with fewer than two distinct xs."""
    if len(xs) < 2 or len(set(xs)) < 2:
        return None
    mx, my = math.fsum(xs) / len(xs), math.fsum(ys) / len(ys)
    sxx = math.fsum((x - mx) ** 2 for x in xs)
    sxy = math.fsum((x - mx) * (y - my) for x, y in zip(xs, ys))
    slope = sxy / sxx
    return slope, my - slope * mx


def normalized_completion_time(fit: tuple[float, float], test: str) -> float:
    """The fit at the middle of the paper's range: 4 m (position), 3 m/s (velocity)."""
    lo, hi = FIT_X[test][1]
    return fit[1] + fit[0] * (lo + hi) / 2


def deviation(fit: tuple[float, float], test: str) -> float:
    """|fit(end of range) - fit(start of range)|: small for a flat line."""
    lo, hi = FIT_X[test][1]
    return abs((fit[1] + fit[0] * hi) - (fit[1] + fit[0] * lo))


def _mean(values: Iterable[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return math.fsum(v) / len(v) if v else None


def combination_table(rows: Sequence[TrialRow],
                      choices: dict[tuple[int, str, str, str], "GainChoice"] | None = None) -> list[CombinationRow]:
    """Per combination, in the order its first measured trial appears: the paper's metrics."""
    groups: dict[tuple[int, str, str, str], list[TrialRow]] = {}
    for r in rows:
        if r.phase == "test":
            groups.setdefault(r.combination, []).append(r)
    out = []
    for key, trials in groups.items():
        done = [r for r in trials if r.outcome == "completed" and r.completion_time is not None]
        ran = [r for r in trials if r.outcome != "error"]
        fit = linear_fit([r.x for r in done], [r.completion_time for r in done])
        tilts = [r.max_tilt_deg for r in ran if r.max_tilt_deg is not None]
        choice = (choices or {}).get(key)
        out.append(CombinationRow(
            key[0], trials[0].style, key[1], key[2], key[3], trials[0].gain,
            None if choice is None else choice.comfortable, len(trials), len(done), len(trials) - len(done),
            None if fit is None else fit[0], None if fit is None else fit[1],
            None if fit is None else normalized_completion_time(fit, key[3]),
            None if fit is None else deviation(fit, key[3]),
            _mean(tilts), statistics.stdev(tilts) if len(tilts) > 1 else None,
            _mean(r.max_normalized_lisa_force for r in ran),
            _mean(r.cop_saturated_share for r in ran), _mean(r.slow_cop_reversal_rate for r in ran)))
    return out


@dataclass(frozen=True)
class PracticeRow(_Combination):
    """One line of practice.csv: how one candidate gain did in practice, and whether it was kept."""

    gain: float
    trials: int
    completed: int
    mean_completion_time: float | None
    comfortable: bool
    chosen: bool


@dataclass(frozen=True)
class PracticeRoundRow(PracticeRow):
    """A line of practice.csv of a study with ``practice.extend``: also the round the trials ran in (0: the
    grid; a retried gain has two lines, its first attempt not chosen)."""

    round: int


def practice_table(choices: Sequence["GainChoice"], styles: dict[int, str],
                   rounds: bool = False) -> list[PracticeRow]:
    if rounds:
        return [PracticeRoundRow(c.combination.subject, styles[c.combination.subject], c.combination.lisa,
                                 c.combination.mapping, c.combination.test, s.gain, s.trials, s.completed,
                                 s.mean_time, s.comfortable, chosen, r)
                for c in choices
                for r, s, chosen in sorted([*((r, s, s.gain == c.gain) for r, s in zip(c.rounds, c.candidates)),
                                            *((r, s, False) for r, s in c.retried)],
                                           key=lambda e: (e[1].gain, e[0]))]
    return [PracticeRow(c.combination.subject, styles[c.combination.subject], c.combination.lisa,
                        c.combination.mapping, c.combination.test, s.gain, s.trials, s.completed, s.mean_time,
                        s.comfortable, s.gain == c.gain)
            for c in choices for s in c.candidates]


# --- paired sections (pairing: sections) ----------------------------------------------------------
@dataclass(frozen=True)
class PairedRow:
    """One line of paired.csv: a measured trial with LISA on and the LISA-off trial of the same seed."""

    subject: int
    style: str
    mapping: str
    test: str
    index: int
    same_target: bool
    target_distance: float
    target_speed: float | None
    gain_off: float
    gain_on: float
    outcome_off: str
    outcome_on: str
    completion_time_diff: float | None
    max_tilt_diff: float | None
    max_force_diff: float | None


PAIRED_METRICS = (("completion_time", "completion time (s)"), ("max_tilt", "max tilt (deg)"),
                  ("max_force", "max LISA force (fraction of body weight)"))


@dataclass(frozen=True)
class PairedSummaryRow:
    """One line of paired_summary.csv: per subject and combination, the on - off differences' median and a
    two-sided sign test (``k_negative`` of ``n`` nonzero differences below zero, i.e. smaller with LISA on)."""

    subject: int
    style: str
    mapping: str
    test: str
    pairs: int
    completion_time_n: int
    completion_time_median: float | None
    completion_time_k_negative: int
    completion_time_p: float | None
    max_tilt_n: int
    max_tilt_median: float | None
    max_tilt_k_negative: int
    max_tilt_p: float | None
    max_force_n: int
    max_force_median: float | None
    max_force_k_negative: int
    max_force_p: float | None


def _diff(on: float | None, off: float | None) -> float | None:
    return None if on is None or off is None else on - off


def paired_table(rows: Sequence[TrialRow]) -> list[PairedRow]:
    """Every measured LISA-on trial against the LISA-off trial of the same subject, mapping, test and index
    (the same seed under ``pairing: sections``), in the order of the LISA-off trials."""
    on = {(r.subject, r.mapping, r.test, r.index): r for r in rows if r.phase == "test" and r.lisa == "on"}
    out = []
    for a in rows:
        b = on.get((a.subject, a.mapping, a.test, a.index))
        if a.phase != "test" or a.lisa != "off" or b is None:
            continue
        done = a.outcome == b.outcome == "completed"
        out.append(PairedRow(a.subject, a.style, a.mapping, a.test, a.index,
                             (a.target_distance, a.target_speed) == (b.target_distance, b.target_speed),
                             a.target_distance, a.target_speed, a.gain, b.gain, a.outcome, b.outcome,
                             _diff(b.completion_time, a.completion_time) if done else None,
                             _diff(b.max_tilt_deg, a.max_tilt_deg),
                             _diff(b.max_normalized_lisa_force, a.max_normalized_lisa_force)))
    return out


def sign_test(diffs: Sequence[float]) -> tuple[int, int, float | None]:
    """(nonzero differences, how many below zero, two-sided sign test p; None without a nonzero one)."""
    from scipy.stats import binomtest

    nonzero = [d for d in diffs if d != 0]
    k = sum(1 for d in nonzero if d < 0)
    return len(nonzero), k, float(binomtest(k, len(nonzero), 0.5).pvalue) if nonzero else None


def paired_summary(pairs: Sequence[PairedRow]) -> list[PairedSummaryRow]:
    groups: dict[tuple[int, str, str, str], list[PairedRow]] = {}
    for p in pairs:
        groups.setdefault((p.subject, p.style, p.mapping, p.test), []).append(p)
    out = []
    for key, group in groups.items():
        cols: list[Any] = []
        for name, _ in PAIRED_METRICS:
            diffs = [d for p in group if (d := getattr(p, name + "_diff")) is not None]
            n, k, pvalue = sign_test(diffs)
            cols += [n, statistics.median(diffs) if diffs else None, k, pvalue]
        out.append(PairedSummaryRow(*key, len(group), *cols))
    return out


# --- the paper's findings ------------------------------------------------------------------------
@dataclass(frozen=True)
class Finding:
    claim: str
    paper: str
    verdict: str        # yes, partly, no, n/a
    numbers: str


def _f(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def _most(k: int, n: int) -> str:
    return "n/a" if n == 0 else "yes" if 2 * k > n else "no"


def _spearman(xs: Sequence[float], ys: Sequence[float]) -> float | None:
    def ranks(v: Sequence[float]) -> list[float]:
        order = sorted(range(len(v)), key=lambda i: v[i])
        r = [0.0] * len(v)
        i = 0
        while i < len(order):
            j = i
            while j + 1 < len(order) and v[order[j + 1]] == v[order[i]]:
                j += 1
            for k in range(i, j + 1):
                r[order[k]] = (i + j) / 2 + 1
            i = j + 1
        return r

    if len(xs) < 3:
        return None
    rx, ry = ranks(xs), ranks(ys)
    mx, my = math.fsum(rx) / len(rx), math.fsum(ry) / len(ry)
    sxy = math.fsum((a - mx) * (b - my) for a, b in zip(rx, ry))
    sxx, syy = math.fsum((a - mx) ** 2 for a in rx), math.fsum((b - my) ** 2 for b in ry)
    return sxy / math.sqrt(sxx * syy) if sxx > 0 and syy > 0 else None


def findings(combos: Sequence[CombinationRow]) -> list[Finding]:
    """The paper's qualitative findings (sec. V, MODEL.md section 10), each held against the combinations."""
    f = _Findings(combos)
    return [*f.better_with(), f.gains(), f.tilts(), f.tilt_change(), f.benefit(), f.best_performers(),
            f.velocity_gains(), f.forces(), f.lisa_off_force(), *f.robot_cop(), f.oscillation_and_gain(),
            Finding("Survey: more subjects preferred FF with force feedback; FF + position test the hardest",
                    "sec. V-E, Fig. 10", "n/a",
                    "a synthetic pilot fills in no survey; its practice and results do not depend on order, "
                    "fatigue or learning")]


class _Findings:
    """The combinations, indexed, and one method per finding of the paper (numbered as in report.md)."""

    def __init__(self, combos: Sequence[CombinationRow]) -> None:
        self.combos = combos
        self.by = {c.combination: c for c in combos}
        self.subjects = sorted({c.subject for c in combos})
        self.style = {c.subject: c.style for c in combos}
        self.hgst = [s for s in self.subjects if self.style[s] == "hgst"]
        self.lglt = [s for s in self.subjects if self.style[s] == "lglt"]
        self.cells = sorted({(c.lisa, c.mapping, c.test) for c in combos})

    def value(self, s: int, lisa: str, m: str, t: str, attr: str) -> float | None:
        c = self.by.get((s, lisa, m, t))
        return None if c is None else getattr(c, attr)

    def style_cells(self, attr: str, lower: bool) -> tuple[int, int, str]:
        """Cells where every HGST subject is below (lower=True) or above every LGLT subject."""
        k = n = 0
        for cell in self.cells:
            h = [v for s in self.hgst if (v := self.value(s, *cell, attr)) is not None]
            g = [v for s in self.lglt if (v := self.value(s, *cell, attr)) is not None]
            if h and g:
                n += 1
                k += (max(h) < min(g)) if lower else (min(h) > max(g))
        means = ", ".join(f"{name} {_f(_mean(self.value(s, *cell, attr) for s in group for cell in self.cells), '.3g')}"
                          for name, group in (("HGST", self.hgst), ("LGLT", self.lglt)))
        return k, n, means

    def on_minus_off(self, attr: str) -> dict[int, float]:
        """Per subject, the mean over mappings and tests of ``attr`` with LISA on minus off."""
        means = {}
        for s in self.subjects:
            d = [on - off for m in ("fb", "ff") for t in ("position", "velocity")
                 if (on := self.value(s, "on", m, t, attr)) is not None
                 and (off := self.value(s, "off", m, t, attr)) is not None]
            if d:
                means[s] = math.fsum(d) / len(d)
        return means

    def per_subject(self, values: dict[int, float]) -> str:
        return (", ".join(f"S{s} ({self.style[s].upper()}) {values[s]:+.2f}" for s in self.subjects if s in values)
                or "no subject ran both sections")

    def both_styles(self) -> bool:
        return bool(self.hgst and self.lglt)

    def better_with(self) -> list[Finding]:
        """1, 2: better with FB; better with force feedback (normalised completion time)."""
        out = []
        for claim, paper, varied, a, b in (
                ("Most subjects performed better (shorter normalised completion time) with FB than with FF mapping",
                 "most subjects (sec. V-A)", "mapping", "fb", "ff"),
                ("Most subjects performed better with the force feedback on (LISA on) than off",
                 "most subjects (sec. V-A)", "lisa", "on", "off")):
            pairs: list[tuple[int, float, float]] = []
            for s in self.subjects:
                for lisa, m, t in self.cells:
                    if (varied == "lisa" and lisa != a) or (varied == "mapping" and m != a):
                        continue
                    key_b = (s, b if varied == "lisa" else lisa, b if varied == "mapping" else m, t)
                    va, vb = (self.by[k].normalized_completion_time if k in self.by else None
                              for k in ((s, lisa, m, t), key_b))
                    if va is not None and vb is not None:
                        pairs.append((s, va, vb))
            wins = {s: sum(1 for p in pairs if p[0] == s and p[1] < p[2]) for s in self.subjects}
            counts = {s: sum(1 for p in pairs if p[0] == s) for s in self.subjects}
            better = [s for s in self.subjects if counts[s] and 2 * wins[s] > counts[s]]
            rated = [s for s in self.subjects if counts[s]]
            la, lb = (f"LISA {a}", f"LISA {b}") if varied == "lisa" else (a.upper(), b.upper())
            out.append(Finding(claim, paper, _most(len(better), len(rated)),
                               "no subject has both to compare" if not pairs else
                               f"{la} shorter in {sum(wins.values())} of {len(pairs)} paired combinations; "
                               f"{len(better)} of {len(rated)} subjects better with {la} in most of theirs "
                               f"({', '.join(f'S{s}' for s in better) or 'none'}); median "
                               f"{statistics.median([p[1] for p in pairs]):.2f} s ({la}) vs "
                               f"{statistics.median([p[2] for p in pairs]):.2f} s ({lb})"))
        return out

    def gains(self) -> Finding:
        """3: HGST chose higher gains, especially with FF."""
        k, n, _ = self.style_cells("gain", lower=False)
        per_map, ratio = [], {}
        for m in ("fb", "ff"):
            h = _mean(self.value(s, *cell, "gain") for s in self.hgst for cell in self.cells if cell[1] == m)
            g = _mean(self.value(s, *cell, "gain") for s in self.lglt for cell in self.cells if cell[1] == m)
            if h is not None and g is not None:
                ratio[m] = h / g
                per_map.append(f"{m.upper()}: mean gain HGST {h:.3g} vs LGLT {g:.3g} ({h / g:.2f}x)")
        verdict = _most(k, n) if self.both_styles() else "n/a"
        if verdict == "yes" and len(ratio) == 2 and ratio["ff"] <= ratio["fb"]:
            verdict = "partly"          # higher, but not especially with FF
        return Finding("HGST subjects chose higher mapping gains than LGLT subjects, especially with FF",
                       "subjects 3 and 7 (sec. V-B, Fig. 8)", verdict,
                       f"every HGST gain above every LGLT gain in {k} of {n} combinations; " + "; ".join(per_map))

    def hgst_below(self, attr: str, claim: str, where: str, what: str, means_label: str) -> Finding:
        """A finding that the HGST subjects' ``attr`` is below the LGLT subjects' in most combinations."""
        k, n, means = self.style_cells(attr, lower=True)
        return Finding(claim, where, _most(k, n) if self.both_styles() else "n/a",
                       f"every HGST {what} below every LGLT one in {k} of {n} combinations; {means_label}: {means}")

    def tilts(self) -> Finding:
        """4: HGST tilted less."""
        return self.hgst_below("max_tilt_mean", "HGST subjects tilted less than LGLT subjects in most combinations",
                               "subjects 3 and 7 (sec. V-B, Fig. 7c)", "mean max tilt", "mean max tilt (deg)")

    def tilt_change(self) -> Finding:
        """5: LGLT tilted more with LISA on; HGST did not."""
        deltas = self.on_minus_off("max_tilt_mean")
        hd, gd = [deltas[s] for s in self.hgst if s in deltas], [deltas[s] for s in self.lglt if s in deltas]
        if hd and gd:
            lglt_more = sum(1 for d in gd if d > 0)
            verdict = ("yes" if 2 * lglt_more > len(gd) and max(hd) < min(gd) else
                       "partly" if _mean(hd) < _mean(gd) else "no")
        else:
            verdict = "n/a"
        return Finding("LGLT subjects tilted more with LISA on than off; HGST subjects did not",
                       "sec. V-B, Fig. 7c", verdict,
                       "mean change of max tilt, on - off (deg): " + self.per_subject(deltas))

    def benefit(self) -> Finding:
        """6: force feedback benefited HGST little."""
        benefit = {s: -d for s, d in self.on_minus_off("normalized_completion_time").items()}
        hb, gb = [benefit[s] for s in self.hgst if s in benefit], [benefit[s] for s in self.lglt if s in benefit]
        if hb and gb:
            hm, gm = _mean(abs(b) for b in hb), _mean(gb)
            verdict = "yes" if gm > 0 and hm < gm else "partly" if hm < _mean(abs(b) for b in gb) else "no"
        else:
            verdict = "n/a"
        return Finding("The force feedback benefited HGST subjects little (LGLT subjects gained more)",
                       "subjects 3 and 7 (sec. V-B)", verdict,
                       "mean gain in normalised completion time from LISA on, off - on (s): " + self.per_subject(benefit))

    def best_performers(self) -> Finding:
        """7: HGST subjects the best performers in most combinations."""
        k = n = 0
        for cell in self.cells:
            ranked = sorted((v, s) for s in self.subjects
                            if (v := self.value(s, *cell, "normalized_completion_time")) is not None)
            if self.both_styles() and len(ranked) > len(self.hgst):
                n += 1
                k += {s for _, s in ranked[:len(self.hgst)]} == set(self.hgst)
        plural = "s" if len(self.hgst) > 1 else ""
        return Finding("The HGST subjects were the best performers (shortest normalised completion times)",
                       "subjects 3 and 7 the two best in 5 of 8 combinations (sec. V-B)",
                       "n/a" if n == 0 else "yes" if 2 * k >= n else "no",
                       f"the HGST subject{plural} ({', '.join(f'S{s}' for s in self.hgst)}) had the "
                       f"{len(self.hgst)} shortest normalised time{plural} in {k} of {n} combinations")

    def velocity_gains(self) -> Finding:
        """8: FB gains higher in the velocity test than in the position test, for all subjects."""
        pairs = [(self.value(s, lisa, "fb", "velocity", "gain"), self.value(s, lisa, "fb", "position", "gain"))
                 for s in self.subjects for lisa in ("off", "on")]
        pairs = [p for p in pairs if p[0] is not None and p[1] is not None]
        k = sum(1 for v, p in pairs if v > p)
        return Finding("With FB, every subject chose a higher gain in the velocity test than in the position test",
                       "all subjects (sec. V-B, Fig. 8)",
                       "n/a" if not pairs else "yes" if k == len(pairs) else "partly" if 2 * k > len(pairs) else "no",
                       f"higher in {k} of {len(pairs)} subject-sections" +
                       (f"; equal in {sum(1 for v, p in pairs if v == p)}" if pairs else ""))

    def forces(self) -> Finding:
        """9: HGST smaller normalised LISA force."""
        return self.hgst_below("max_force_mean",
                               "HGST subjects had smaller max normalised LISA forces than LGLT subjects",
                               "sec. V-D, Fig. 7d", "mean", "mean (fraction of body weight)")

    def lisa_off_force(self) -> Finding:
        """10: LISA off: max normalised force ~1-2.3 %."""
        off = [c.max_force_mean for c in self.combos if c.lisa == "off" and c.max_force_mean is not None]
        if off:
            lo, hi = min(off) * 100, max(off) * 100
            verdict = "yes" if lo >= 1.0 and hi <= 2.3 else "no" if hi < 1.0 or lo > 2.3 else "partly"
        else:
            verdict, lo, hi = "n/a", None, None
        return Finding("With LISA off, the max normalised LISA force is about 1-2.3 % of body weight",
                       "all subjects (sec. V-D)", verdict,
                       f"per-combination means from {_f(lo)} to {_f(hi)} % over {len(off)} LISA-off combinations")

    def robot_cop(self) -> list[Finding]:
        """11, 12: robot CoP under FB: snaps to its limit; oscillates when slow."""
        out = []
        for attr, claim, unit in (
                ("cop_saturated_share_mean", "Under FB the robot CoP snaps to its limit (more than under FF)",
                 "share of time at the limit"),
                ("slow_cop_reversal_rate_mean", "Under FB the robot CoP oscillates around the CoM when the robot "
                                                "moves slowly (more than under FF)", "reversals per second while slow")):
            pairs = [(self.value(s, lisa, "fb", t, attr), self.value(s, lisa, "ff", t, attr))
                     for s in self.subjects for lisa in ("off", "on") for t in ("position", "velocity")]
            pairs = [p for p in pairs if p[0] is not None and p[1] is not None]
            k = sum(1 for a, b in pairs if a > b)
            out.append(Finding(claim, "both styles (sec. V-C, Fig. 9b)", _most(k, len(pairs)),
                               f"FB above FF in {k} of {len(pairs)} paired combinations; mean {unit}: FB "
                               f"{_f(_mean(a for a, _ in pairs), '.3g')}, FF {_f(_mean(b for _, b in pairs), '.3g')}"))
        return out

    def oscillation_and_gain(self) -> Finding:
        """13: oscillation frequency grows with the FB gain."""
        fb = [(c.gain, c.slow_cop_reversal_rate_mean) for c in self.combos
              if c.mapping == "fb" and c.slow_cop_reversal_rate_mean is not None]
        rho = _spearman([g for g, _ in fb], [r for _, r in fb])
        return Finding("Under FB the CoP oscillation's frequency grows with the mapping gain",
                       "sec. V-C", "n/a" if rho is None else "yes" if rho >= 0.5 else "partly" if rho > 0 else "no",
                       f"Spearman rank correlation of gain and slow reversal rate over {len(fb)} FB combinations: "
                       f"{_f(rho)}")


# --- the combinations' order in tables and figures ------------------------------------------------
def combination_cells(combos: Sequence["CombinationRow"]) -> list[tuple[str, str, str]]:
    order_sec = {"off": 0, "on": 1}
    order_map = {"fb": 0, "ff": 1}
    order_test = {"position": 0, "velocity": 1}
    return sorted({(c.lisa, c.mapping, c.test) for c in combos},
                  key=lambda k: (order_sec[k[0]], order_map[k[1]], order_test[k[2]]))


def cell_label(cell: tuple[str, str, str]) -> str:
    return f"LISA {cell[0]}\n{cell[1].upper()} {cell[2]}"


# --- report --------------------------------------------------------------------------------------
def _md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def write_report(study: "Study", rows: Sequence[TrialRow], combos: Sequence[CombinationRow],
                 practice: Sequence[PracticeRow], found: Sequence[Finding], figures: dict[str, str], out: Path,
                 choices: Sequence["GainChoice"] = (), paired: Sequence[PairedSummaryRow] = ()) -> None:
    """report.md: the protocol, the gains, the paper's metrics and findings, the trials not completed."""
    parts = [*_report_protocol(study, rows), *_report_gains(study, combos, figures),
             *_report_extension(study, choices), *_report_metrics(combos, figures), *_report_paired(study, paired),
             *_report_findings(found), *_report_failures(rows),
             "## Files\n\n`trials.csv` (one row per trial, practice and measured), `combinations.csv` (per "
             "subject and combination), `practice.csv` (every candidate gain"
             + (", with the round it ran in" if study.extend is not None else "") + "), "
             + ("`paired.csv` (every LISA-on measured trial less its LISA-off pair), `paired_summary.csv` "
                "(their medians and sign tests), " if study.pairing == "sections" else "")
             + "`trials/` (every trial's full summary and where it ran), `journal.jsonl` (what ran when).\n"]
    text = "\n".join(p for p in parts if p != "")
    tmp = out / "report.md.part"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, out / "report.md")


def _target_text(spec: Any) -> str:
    if spec == "random":
        return "random in the paper's ranges"
    return ", ".join(f"{k} {'random' if v == 'random' else v}" for k, v in spec.items())


def _report_protocol(study: "Study", rows: Sequence[TrialRow]) -> list[str]:
    measured = [r for r in rows if r.phase == "test"]
    outcomes = {o: sum(1 for r in rows if r.outcome == o) for o in ("completed", "timeout", "fell", "error")}
    gains = "; ".join(f"{m.upper()}: " + ", ".join(f"{g:g}" for g in gs) for m, gs in study.practice_gains.items())
    return [
        f"# Study `{study.name}`\n", study.description.strip() + "\n" if study.description else "",
        f"Study file: `{study.path.name}`. {len(study.subjects)} synthetic subjects, "
        f"{len(study.combinations)} combinations, {len(rows)} trials ({len(rows) - len(measured)} practice, "
        f"{len(measured)} measured): " + ", ".join(f"{n} {o}" for o, n in outcomes.items() if n) + ".\n",
        "## Protocol\n",
        f"- Sections, in order: LISA {', then LISA '.join(study.lisa)}. Within a section each subject "
        f"takes the mappings in its own order, and within a mapping the tests {', then '.join(study.tests)}.",
        f"- Practice: every candidate gain ({gains}) on {study.practice_trials} practice trial(s); targets: " +
        "; ".join(f"{t} {_target_text(v)}" for t, v in study.practice_targets.items() if t in study.tests) + ".",
        f"- Gain choice: {gain_rule(study)}",
        f"- Then the gain is fixed and {study.trials} measured trials follow; targets: " +
        "; ".join(f"{t} {_target_text(v)}" for t, v in study.targets.items() if t in study.tests) +
        " (position 3-5 m; velocity start 1-2 m, speed 2-4 m/s).",
        (f"- Seeds: every trial's seed is `derive_seed({study.seed}, 'subject', id, 'lisa', section, mapping, "
         "test, phase, index)`; the seed sets the target and every noise stream. Practice seeds leave the gain "
         "out, so all candidate gains meet the same targets and noise." if study.pairing != "sections" else
         f"- Seeds: every trial's seed is `derive_seed({study.seed}, 'subject', id, 'paired', mapping, test, "
         "phase, index)`: the section is left out, so each LISA-on trial meets the target and noise of the "
         "LISA-off trial of the same index (`paired.csv`). Practice seeds leave the gain out, so all candidate "
         "gains meet the same targets and noise."),
        "- A synthetic pilot does not learn, tire or remember: the order of sections, mappings and tests is "
        "recorded as the paper's protocol but cannot change a result.\n",
        "### Subjects\n",
        _md_table(["subject", "style", "mapping order", "parameters", "pilot (differs from the style)", "note"],
                  [(f"S{s.id}", s.style.upper(), " then ".join(m.upper() for m in s.mapping_order),
                    ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in s.parameters.items()),
                    ", ".join(f"{k} {v:g}" for k, v in s.pilot.items()), s.note) for s in study.subjects]),
    ]


def _report_gains(study: "Study", combos: Sequence[CombinationRow], figures: dict[str, str]) -> list[str]:
    parts = ["\n## Gains chosen in practice (cf. Fig. 8)\n"]
    if "8" in figures:
        parts.append(f"![gains]({figures['8']})\n")
    cells = combination_cells(combos)
    by = {c.combination: c for c in combos}
    parts.append(_md_table(["subject", *[cell_label(c).replace("\n", ", ") for c in cells]],
                           [(f"S{s.id} ({s.style.upper()})",
                             *[("-" if (c := by.get((s.id, *cell))) is None else
                                f"{c.gain:g}" + ("" if c.gain_comfortable in (None, True) else " (no comfortable gain)"))
                               for cell in cells]) for s in study.subjects]))
    edge = [c for c in combos if study.practice_gains.get(c.mapping)
            and c.gain in (min(study.practice_gains[c.mapping]), max(study.practice_gains[c.mapping]))]
    if edge:
        counts: dict[tuple[str, float], int] = {}
        for c in edge:
            counts[(c.mapping, c.gain)] = counts.get((c.mapping, c.gain), 0) + 1
        parts.append(f"\n{len(edge)} of {len(combos)} chosen gains are an end of the candidate grid ("
                     + ", ".join(f"{n} at {m.upper()} {g:g}" for (m, g), n in sorted(counts.items()))
                     + ("): for those the subject's best gain may lie beyond the grid." if study.extend is None else
                        "): the search beyond the grid practised outward from there (below: the gains still at an end of "
                        "what was practised)."))
    parts.append("\nEvery candidate's practice result is in `practice.csv`.\n")
    return parts


_STOPS = {"steps": "budget ran out ({n} of {max_steps} steps)", "trials": "budget ran out ({used} of {max_trials} "
          "extra trials)", "floor": "the next gain down is below the floor ({floor:g})",
          "uncomfortable": "no gain practised was comfortable: the search steps outward only from a comfortable "
          "choice"}


def _report_extension(study: "Study", choices: Sequence["GainChoice"]) -> list[str]:
    """With ``practice.extend``: what the search beyond the grid did, and per gain at an end why it stopped."""
    ext = study.extend
    if ext is None or not choices:
        return []
    grid = study.practice_gains
    beyond = [c for c in choices if c.gain not in grid[c.combination.mapping]]
    extra = [(c, sum(s.trials for r, s in zip(c.rounds, c.candidates) if r > 0) + sum(s.trials for r, s in c.retried
                                                                                        if r > 0)) for c in choices]
    retries = sum(len(c.retried) for c in choices)
    parts = [f"### The gain search beyond the grid\n\n{sum(n for _, n in extra)} practice trials beyond the grid "
             f"({retries} retried top gain(s)); {len(beyond)} of {len(choices)} chosen gains lie beyond the grid.\n"]
    ends = [c for c in choices if c.stop]
    if not ends:
        parts.append("No chosen gain is at an end of the gains practised: every search bracketed its choice.\n")
        return parts
    used = dict((c.combination, n) for c, n in extra)
    rows = []
    for c in ends:
        gains = [s.gain for s in c.candidates]
        steps = len({r for r, s in zip(c.rounds, c.candidates) if r > 0 and s.gain not in grid[c.combination.mapping]})
        why = _STOPS[c.stop].format(n=steps, max_steps=ext.max_steps, used=used[c.combination],
                                    max_trials=ext.max_trials, floor=ext.floor.get(c.combination.mapping, 0.0))
        rows.append((f"S{c.combination.subject}", f"LISA {c.combination.lisa}, {c.combination.mapping.upper()} "
                     f"{c.combination.test}", f"{c.gain:g}", "highest" if c.gain == max(gains) else "lowest", why))
    parts.append(f"{len(ends)} of {len(choices)} chosen gains are still an end of the gains practised:\n")
    parts.append(_md_table(["subject", "combination", "gain", "end", "why the search stopped"], rows) + "\n")
    return parts


def _report_paired(study: "Study", summary: Sequence[PairedSummaryRow]) -> list[str]:
    if study.pairing != "sections":
        return []
    parts = ["## Paired sections: LISA on - off, trial by trial\n",
             "Each LISA-on measured trial met the target and noise of the LISA-off trial of the same index "
             "(`pairing: sections`); per subject and combination the median of the differences (on - off) and a "
             "two-sided sign test (`k/n`: differences below zero, i.e. smaller with LISA on, of those not zero; "
             "p from `scipy.stats.binomtest`). Completion time over the pairs completed in both sections. Each "
             "section keeps the gain it chose in its own practice.\n"]
    if not summary:
        return [*parts, "No subject ran both sections.\n"]

    def cell(r: PairedSummaryRow, name: str, spec: str) -> str:
        n, med, k, p = (getattr(r, f"{name}_{x}") for x in ("n", "median", "k_negative", "p"))
        return f"{_f(med, spec)} ({k}/{n}, p {_f(p, '.3g')})"

    parts.append(_md_table(["subject", "combination", "pairs", *[label for _, label in PAIRED_METRICS]],
                           [(f"S{r.subject} ({r.style.upper()})", f"{r.mapping.upper()} {r.test}", r.pairs,
                             cell(r, "completion_time", "+.2f"), cell(r, "max_tilt", "+.2f"),
                             cell(r, "max_force", "+.4f")) for r in summary]) + "\n")
    return parts


def _report_metrics(combos: Sequence[CombinationRow], figures: dict[str, str]) -> list[str]:
    parts = ["## Completion time (cf. Fig. 7a, 7b)\n"]
    for key, text in (("7a", "completion time"), ("7b", "normalised completion time and deviation")):
        if key in figures:
            parts.append(f"![{text}]({figures[key]})\n")
    parts.append(_md_table(
        ["subject", "combination", "gain", "completed", "slope", "normalised time (s)", "deviation (s)",
         "max tilt (deg)", "max LISA force (% BW)", "CoP at limit", "slow CoP reversals (1/s)"],
        [(f"S{c.subject}", f"LISA {c.lisa}, {c.mapping.upper()} {c.test}", f"{c.gain:g}",
          f"{c.completed}/{c.trials}", _f(c.slope, ".3f"), _f(c.normalized_completion_time),
          _f(c.deviation), f"{_f(c.max_tilt_mean)} ± {_f(c.max_tilt_std)}",
          _f(None if c.max_force_mean is None else 100 * c.max_force_mean), _f(c.cop_saturated_share_mean, ".3f"),
          _f(c.slow_cop_reversal_rate_mean, ".2f")) for c in combos]))
    parts.append("\nThe fit runs over the completed trials; a timeout or fall counts as a failure and has no "
                 "completion time. Slope in s/m (position) or s/(m/s) (velocity).\n")
    parts.append("## Tilt and LISA force (cf. Fig. 7c, 7d)\n")
    for key, text in (("7c", "max tilt"), ("7d", "max LISA force")):
        if key in figures:
            parts.append(f"![{text}]({figures[key]})\n")
    return parts


def _report_findings(found: Sequence[Finding]) -> list[str]:
    return ["## The paper's findings, held against this study\n",
            "Reported as the synthetic study came out; nothing was tuned to match.\n",
            _md_table(["#", "finding (paper)", "where in the paper", "shown here?", "numbers"],
                      [(i, f.claim, f.paper, f.verdict, f.numbers) for i, f in enumerate(found, 1)]),
            "\n'yes' needs the finding in more than half of the comparisons it names (all of them where the "
            "paper says all; a rank correlation of at least 0.5); 'partly' is a weaker form of it (most but not "
            "all; the means in the right order; a positive correlation below 0.5); 'n/a': the study has no "
            "data for it.\n"]


def _report_failures(rows: Sequence[TrialRow]) -> list[str]:
    failed = [r for r in rows if r.outcome != "completed"]
    if not failed:
        return []
    groups: dict[tuple[str, str, float, str], list[TrialRow]] = {}
    for r in failed:
        groups.setdefault((f"S{r.subject}, LISA {r.lisa}, {r.mapping.upper()} {r.test}", r.phase, r.gain,
                           r.outcome), []).append(r)
    return ["## Trials not completed\n",
            f"{len(failed)} trials ({sum(1 for r in failed if r.phase == 'practice')} in practice, "
            f"{sum(1 for r in failed if r.phase == 'test')} measured); every one is in trials.csv.\n",
            _md_table(["combination", "phase", "gain", "outcome", "trials"],
                      [(*k[:2], f"{k[2]:g}", k[3], len(v)) for k, v in groups.items()]) + "\n"]


__all__ = ["CombinationRow", "Finding", "PracticeRow", "TrialRow", "combination_table", "deviation", "findings",
           "linear_fit", "normalized_completion_time", "read_csv", "trial_row", "write_csv", "cell_label", "combination_cells", "write_report", "practice_table",
           "PairedRow", "PairedSummaryRow", "PracticeRoundRow", "paired_summary", "paired_table", "sign_test"]
