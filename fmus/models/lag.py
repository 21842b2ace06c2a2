"""Exact zero-order-hold discretisations of the linear lags used by the models."""
from __future__ import annotations

import math


def first_order_gain(tau: float, dt: float) -> float:
    """Blend factor a in y+ = y + a (u - y) for a first-order lag of time constant ``tau``."""
    if tau <= 0.0:
        return 1.0
    return 1.0 - math.exp(-dt / tau)


class SecondOrderLag:
    """y'' = wn^2 (u - y) - 2 zeta wn y', stepped exactly with u held over the step.

    The transition matrix is computed once in closed form (under-, critically
    or over-damped), so a step is four multiplications.
    """

    __slots__ = ("p11", "p12", "p21", "p22", "y", "yd")

    def __init__(self, wn: float, zeta: float, dt: float, y0: float = 0.0) -> None:
        t = dt
        if zeta < 1.0:
            sigma, wd = zeta * wn, wn * math.sqrt(1.0 - zeta * zeta)
            e, c, s = math.exp(-sigma * t), math.cos(wd * t), math.sin(wd * t)
            self.p11 = e * (c + sigma / wd * s)
            self.p12 = e * s / wd
            self.p21 = -e * wn * wn / wd * s
            self.p22 = e * (c - sigma / wd * s)
        elif zeta == 1.0:
            e = math.exp(-wn * t)
            self.p11, self.p12 = e * (1.0 + wn * t), e * t
            self.p21, self.p22 = -e * wn * wn * t, e * (1.0 - wn * t)
        else:
            sigma, wd = zeta * wn, wn * math.sqrt(zeta * zeta - 1.0)
            e, c, s = math.exp(-sigma * t), math.cosh(wd * t), math.sinh(wd * t)
            self.p11 = e * (c + sigma / wd * s)
            self.p12 = e * s / wd
            self.p21 = -e * wn * wn / wd * s
            self.p22 = e * (c - sigma / wd * s)
        self.y, self.yd = y0, 0.0

    def step(self, u: float) -> float:
        """Advance one step towards ``u``; returns the new output."""
        d, yd = self.y - u, self.yd
        self.y = u + self.p11 * d + self.p12 * yd
        self.yd = self.p21 * d + self.p22 * yd
        return self.y


def underdamped_wn_for_rise_time(rise_time: float, zeta: float) -> float:
    """Natural frequency whose step response first reaches 100 % at ``rise_time`` (zeta < 1)."""
    wd = (math.pi - math.acos(zeta)) / rise_time
    return wd / math.sqrt(1.0 - zeta * zeta)


def rise_time_100(wn: float, zeta: float) -> float:
    """Time to first reach the final value, s (zeta < 1)."""
    return (math.pi - math.acos(zeta)) / (wn * math.sqrt(1.0 - zeta * zeta))
