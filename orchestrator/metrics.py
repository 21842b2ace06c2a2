"""The paper's per-trial metrics (sec. V, MODEL.md section 10), from a recorded trace.

The paper computed them from its 200 Hz logs; so does this, from the same
variables: the measured human tilt and LISA's load cell.
"""
from __future__ import annotations

import math
from typing import Sequence

G = 9.81
TILT_COLUMN = "mapping.tilt"
FORCE_COLUMN = "lisa.force_measured"


def max_tilt_deg(tilts: Sequence[float], human_height: float) -> float:
    """Largest atan(|x_H - p_H| / h_H) of a trial, deg."""
    return math.degrees(math.atan(max((abs(d) for d in tilts), default=0.0) / human_height))


def max_normalized_force(forces: Sequence[float], human_mass: float) -> float:
    """Largest |F_LISA| / (m_H g) of a trial, as a fraction of body weight."""
    return max((abs(f) for f in forces), default=0.0) / (human_mass * G)
