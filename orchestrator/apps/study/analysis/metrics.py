"""The paper's metrics per combination (sec. V): the Fitts-style fit of completion time, the normalised
completion time and the deviation, the means of tilt, force and the robot CoP's trace metrics; and, under
``pairing: sections``, the trial-by-trial differences LISA on - off with their sign tests. Plain
statistics on the rows (``rows``), nothing of the findings or the report."""
from __future__ import annotations

import math
import statistics
from typing import TYPE_CHECKING, Any, Iterable, Sequence

from ...paper import FIT_X
from .rows import CombinationRow, PairedRow, PairedSummaryRow, PAIRED_METRICS, TrialRow

if TYPE_CHECKING:
    from ..model import GainChoice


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


def mean(values: Iterable[float | None]) -> float | None:
    """The mean of the values that are not None; None when there is none."""
    v = [x for x in values if x is not None]
    return math.fsum(v) / len(v) if v else None


def spearman(xs: Sequence[float], ys: Sequence[float]) -> float | None:
    """Spearman's rank correlation (ties share their mean rank); None with fewer than three points or a
    constant series."""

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


def combination_table(rows: Sequence[TrialRow],
                      choices: dict[tuple[int, str, str, str], "GainChoice"] | None = None) -> list[CombinationRow]:
    """Per combination, in the order its first measured trial appears: the paper's metrics."""
    groups: dict[tuple[int, str, str, str], list[TrialRow]] = {}
    for r in rows:
        if r.phase == "test":
            groups.setdefault(r.combination, []).append(r)
    return [_combination_row(key, trials, (choices or {}).get(key)) for key, trials in groups.items()]


def _combination_row(key: tuple[int, str, str, str], trials: list[TrialRow],
                     choice: "GainChoice | None") -> CombinationRow:
    done = [r for r in trials if r.outcome == "completed" and r.completion_time is not None]
    ran = [r for r in trials if r.outcome != "error"]
    fit = linear_fit([r.x for r in done], [r.completion_time for r in done])
    tilts = [r.max_tilt_deg for r in ran if r.max_tilt_deg is not None]
    fitted = (None, None, None, None) if fit is None else (
        fit[0], fit[1], normalized_completion_time(fit, key[3]), deviation(fit, key[3]))
    intervals = fit_intervals([r.x for r in done], [r.completion_time for r in done], key)
    return CombinationRow(
        key[0], trials[0].style, key[1], key[2], key[3], trials[0].gain,
        None if choice is None else choice.comfortable, len(trials), len(done), len(trials) - len(done),
        *fitted, mean(tilts), statistics.stdev(tilts) if len(tilts) > 1 else None,
        mean(r.max_normalized_lisa_force for r in ran),
        mean(r.cop_saturated_share for r in ran), mean(r.slow_cop_reversal_rate for r in ran), *intervals,
        statistics.median([r.completion_time for r in done]) if done else None,
        mean(float(r.target_exits) for r in ran if r.target_exits is not None))


RESAMPLES = 9999


def fit_intervals(xs: Sequence[float], ys: Sequence[float], key: tuple[int, str, str, str]
                  ) -> tuple[float | None, float | None, float | None, float | None]:
    """95 % percentile intervals of the normalised time and the deviation: the trials (x, time) resampled
    with replacement, the line refitted; seeded by the combination, so the same bytes every run. Resamples
    whose targets all coincide (no line) are left out."""
    import numpy as np

    from ....core.seeds import derive_seed

    if len(xs) < 3 or len(set(xs)) < 2:
        return None, None, None, None
    x, y = np.array(xs, dtype=float), np.array(ys, dtype=float)
    rng = np.random.default_rng(derive_seed(0, "combination", *map(str, key)))
    index = rng.integers(0, len(x), size=(RESAMPLES, len(x)))
    xr, yr = x[index], y[index]
    dx = xr - xr.mean(axis=1, keepdims=True)
    sxx = (dx * dx).sum(axis=1)
    keep = sxx > 0
    slope = (dx * (yr - yr.mean(axis=1, keepdims=True))).sum(axis=1)[keep] / sxx[keep]
    intercept = yr.mean(axis=1)[keep] - slope * xr.mean(axis=1)[keep]
    lo, hi = FIT_X[key[3]][1]
    normalised = intercept + slope * (lo + hi) / 2
    spread = np.abs(slope * (hi - lo))
    n_lo, n_hi = np.percentile(normalised, [2.5, 97.5])
    d_lo, d_hi = np.percentile(spread, [2.5, 97.5])
    return float(n_lo), float(n_hi), float(d_lo), float(d_hi)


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

