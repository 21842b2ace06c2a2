"""The robot's reduced model: an LIP whose CoP is kept inside a tilt band.

Paper sec. IV: mass 15 kg, height 0.5 m, maximum tilt 20 deg, i.e.
|x_R - p_R| <= h_R tan(20 deg) = 0.182 m (MODEL.md section 2). The clamp is
what draws the "snaps" of the robot CoP under FB mapping (paper sec. V-C).
"""
from __future__ import annotations

import math

from .lip import LipPropagator, natural_frequency


def max_tilt_offset(height: float, max_tilt_deg: float) -> float:
    """Largest allowed |x - p|, m."""
    return height * math.tan(math.radians(max_tilt_deg))


def clamp_cop(cop_cmd: float, x: float, max_offset: float) -> tuple[float, bool]:
    """CoP actually applied: the command clamped to x +- max_offset, and whether it was clamped."""
    lo, hi = x - max_offset, x + max_offset
    if cop_cmd < lo:
        return lo, True
    if cop_cmd > hi:
        return hi, True
    return cop_cmd, False


class RobotLip:
    """State and step of the robot LIP with the tilt limit."""

    def __init__(self, height: float, max_tilt_deg: float, dt: float, x0: float = 0.0, v0: float = 0.0) -> None:
        self.height = height
        self.w = natural_frequency(height)
        self.max_offset = max_tilt_offset(height, max_tilt_deg)
        self.lip = LipPropagator(self.w, dt)
        self.x, self.v = x0, v0
        self.cop = x0
        self.saturated = False

    def step(self, cop_cmd: float) -> None:
        """Apply ``cop_cmd`` (clamped) over one step."""
        self.cop, self.saturated = clamp_cop(cop_cmd, self.x, self.max_offset)
        self.x, self.v = self.lip.step(self.x, self.v, self.cop)

    @property
    def tilt_deg(self) -> float:
        """Tilt angle of the CoP-to-CoM line, atan((x - p) / h), deg."""
        return math.degrees(math.atan((self.x - self.cop) / self.height))
