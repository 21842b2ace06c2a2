"""The paper's per-trial metrics (sec. V, MODEL.md section 10), from a recorded trace.

The paper computed them from its 200 Hz logs; so does this, from the same
variables: the measured human tilt and LISA's load cell.
"""
from __future__ import annotations

import math
from typing import Sequence

from fmus.models import G

TILT_COLUMN = "mapping.tilt"
FORCE_COLUMN = "lisa.force_measured"


def max_tilt_deg(tilts: Sequence[float], human_height: float) -> float:
    """Largest atan(|x_H - p_H| / h_H) of a trial, deg."""
    return math.degrees(math.atan(max((abs(d) for d in tilts), default=0.0) / human_height))


def max_normalized_force(forces: Sequence[float], human_mass: float) -> float:
    """Largest |F_LISA| / (m_H g) of a trial, as a fraction of body weight."""
    return max((abs(f) for f in forces), default=0.0) / (human_mass * G)


# --- the robot CoP under FB (paper sec. V-C): snaps to its limit, oscillates when slow ---------------
SATURATED_COLUMN = "robot.saturated"
ROBOT_X_COLUMN = "robot.x"
ROBOT_COP_COLUMN = "robot.cop"
ROBOT_V_COLUMN = "robot.v"
SLOW_SPEED = 0.5
"""m/s: below it the robot 'moves slowly' (the paper gives no number; an assumption)."""


def saturated_share(times: Sequence[float], saturated: Sequence[float], start: float) -> float | None:
    """Share of the samples from ``start`` (the countdown's end) with the robot CoP at its limit."""
    flags = [s for t, s in zip(times, saturated) if t >= start]
    return sum(1 for s in flags if s) / len(flags) if flags else None


def slow_cop_reversal_rate(times: Sequence[float], x: Sequence[float], cop: Sequence[float],
                           v: Sequence[float], start: float, slow: float = SLOW_SPEED) -> float | None:
    """Sign changes of (robot CoP - CoM) per second while |v| < ``slow``, from ``start`` on.

    Each change is a switch between accelerating and braking: the high-frequency
    oscillation of the robot CoP around its CoM that the paper sees under FB.
    Only pairs of consecutive samples that are both slow count, and their
    duration is the time base. None when the robot never moved slowly.
    """
    reversals, slow_time = 0, 0.0
    prev: tuple[float, bool] | None = None
    for t, xi, pi, vi in zip(times, x, cop, v):
        if t < start or abs(vi) >= slow:
            prev = None
            continue
        ahead = pi > xi
        if prev is not None:
            slow_time += t - prev[0]
            reversals += ahead != prev[1]
        prev = (t, ahead)
    return reversals / slow_time if slow_time > 0.0 else None


# --- the hold (paper sec. IV: 3 s inside the target) -------------------------------------------------
HOLD_COLUMN = "task.hold_time"


def target_exits(hold_times: Sequence[float]) -> int:
    """How often the robot's CoM left the target after entering it: the hold timer falling back to 0. Each exit
    restarts the hold, so under FB position an exit or two, not the approach, makes most of a trial's spread."""
    return sum(1 for before, now in zip(hold_times, hold_times[1:]) if before > 0.0 and now == 0.0)
