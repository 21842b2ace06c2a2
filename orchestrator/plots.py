"""The trial plot, in the spirit of the paper's Fig. 9: human above (normalised by CoM
height), robot and target below, against time."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence


def plot_trial(path: Path, times: Sequence[float], columns: dict[str, Sequence[float]], *,
               human_height: float, target_width: float | None, title: str, countdown: float = 0.0) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_h, ax_r) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
    fig.suptitle(title, fontsize=11)

    def col(name: str) -> Sequence[float] | None:
        return columns.get(name)

    for name, label, style in (("lisa.position", "human CoM $x_H/h_H$ (LISA)", "-"),
                               ("forceplate.cop_x_measured", "human CoP $p_H/h_H$ (forceplate)", "-")):
        values = col(name)
        if values is not None:
            ax_h.plot(times, [v / human_height for v in values], style, lw=1.2, label=label)
    ax_h.set_ylabel("human position / $h_H$")
    ax_h.legend(loc="upper right", fontsize=8)
    ax_h.grid(alpha=0.3)

    target = col("task.target_x")
    if target is not None:
        if target_width:
            half = target_width / 2
            ax_r.fill_between(times, [x - half for x in target], [x + half for x in target],
                              color="tab:green", alpha=0.15, label=f"target ({target_width:g} m wide)")
        ax_r.plot(times, target, color="tab:green", lw=1.0, ls="--", label="target centre")
    for name, label, kw in (("robot.x", "robot CoM $x_R$", {"color": "tab:blue", "lw": 1.5}),
                            ("robot.cop", "robot CoP $p_R$", {"color": "tab:orange", "lw": 0.8})):
        values = col(name)
        if values is not None:
            ax_r.plot(times, values, label=label, **kw)
    ax_r.set_ylabel("robot position (m)")
    ax_r.set_xlabel("time (s)")
    ax_r.legend(loc="upper left", fontsize=8)
    ax_r.grid(alpha=0.3)
    if countdown:
        for ax in (ax_h, ax_r):
            ax.axvline(countdown, color="grey", lw=0.8, ls=":")
    fig.savefig(path, dpi=110)
    plt.close(fig)
