"""sweep.png: normalised completion time and max tilt against a sweep's value (matplotlib, off screen).

One column per mapping x test, a row per metric; a thin line per subject (its colour as in the study's
figures, its style's marker: LGLT circles, HGST squares), the median per style thick; LISA on solid,
LISA off dotted. With more than one swept parameter the first is the x axis and each value of the others
gets a line of its own.
"""
from __future__ import annotations

import statistics
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from .analysis import cell_label
from .figures import _finish, _subject_colors

if TYPE_CHECKING:
    from .model import SweepStudy
    from .sweep import SweepRow

METRICS = (("normalized_completion_time", "normalised completion\ntime (s)"),
           ("max_tilt_mean", "max human tilt,\nmean (deg)"))
MARKERS = {"lglt": "o", "hgst": "s"}
SECTION_LINE = {"on": "-", "off": ":"}


def _series(rows: Sequence["SweepRow"], attr: str, cell: tuple[str, str], section: str
            ) -> dict[tuple[Any, ...], list[tuple[Any, float | None]]]:
    """(subject, style, values of the other parameters) -> [(x, value)] in the sweep's order."""
    out: dict[tuple[Any, ...], list[tuple[Any, float | None]]] = {}
    for r in rows:
        c = r.combination
        if (c.mapping, c.test) == cell and c.lisa == section:
            out.setdefault((c.subject, c.style, r.values[1:]), []).append((r.values[0], getattr(c, attr)))
    return out


def _median_line(series: dict[tuple[Any, ...], list[tuple[Any, float | None]]], style: str, rest: tuple[Any, ...]
                 ) -> tuple[list[Any], list[float]]:
    by_x: dict[Any, list[float]] = {}
    for (_, st, r), points in series.items():
        if st == style and r == rest:
            for x, y in points:
                by_x.setdefault(x, [])
                if y is not None:
                    by_x[x].append(y)
    xs = [x for x in by_x if by_x[x]]
    return xs, [statistics.median(by_x[x]) for x in xs]


def _panel(ax: Any, rows: Sequence["SweepRow"], attr: str, cell: tuple[str, str], sections: Sequence[str],
           colors: dict[int, Any]) -> None:
    for section in sections:
        series = _series(rows, attr, cell, section)
        line = SECTION_LINE.get(section, "-")
        for (subject, style, rest), points in series.items():
            ax.plot([x for x, _ in points], [float("nan") if y is None else y for _, y in points], line,
                    marker=MARKERS.get(style, "o"), color=colors[subject], lw=0.9, ms=4, alpha=0.7,
                    label=f"S{subject} ({style.upper()})" if section == sections[-1] and not rest else None)
        for style in sorted({st for _, st, _ in series}):
            for rest in sorted({r for _, st, r in series if st == style}, key=repr):
                xs, ys = _median_line(series, style, rest)
                tail = f", {', '.join(map(str, rest))}" if rest else ""
                ax.plot(xs, ys, line, marker=MARKERS.get(style, "o"), color="black", lw=2.8, ms=7,
                        label=f"median {style.upper()}, LISA {section}{tail}")
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)


def write_sweep_figure(study: "SweepStudy", rows: Sequence["SweepRow"], out: Path) -> str | None:
    """sweep.png in ``out``; returns its file name (None: no combinations to draw)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return None
    order = {"fb": 0, "ff": 1, "position": 0, "velocity": 1}
    cells = sorted({(r.combination.mapping, r.combination.test) for r in rows},
                   key=lambda c: (order[c[0]], order[c[1]]))
    sections = [s for s in ("off", "on") if any(r.combination.lisa == s for r in rows)]
    colors = _subject_colors(sorted({r.combination.subject for r in rows}))
    fig, axes = plt.subplots(len(METRICS), len(cells), figsize=(3.2 * len(cells) + 2.5, 2.8 * len(METRICS) + 0.8),
                             squeeze=False, sharex=True)
    for j, cell in enumerate(cells):
        for i, (attr, ylabel) in enumerate(METRICS):
            ax = axes[i][j]
            _panel(ax, rows, attr, cell, sections, colors)
            if i == 0:
                ax.set_title(cell_label(("x", *cell)).split("\n")[1], fontsize=9)
            if j == 0:
                ax.set_ylabel(ylabel, fontsize=8)
            if i == len(METRICS) - 1:
                ax.set_xlabel(study.sweep[0].parameter, fontsize=8)
    axes[0][-1].legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    axes[0][-1].text(1.02, -0.1, "LISA on: solid\nLISA off: dotted\nthick: the style's median", fontsize=6,
                     transform=axes[0][-1].transAxes, va="top")
    _finish(fig, f"Sweep {study.name}", out / "sweep.png")
    return "sweep.png"
