"""Seeded noise. Every stochastic model owns its generator (state lives on the
instance: FMUs hosted in one interpreter share module globals), seeded from
the scenario seed, so the same seed gives the same run bit for bit.

Normal deviates come from Box-Muller on ``random.Random``: Mersenne Twister
and libm's log/sqrt/cos/sin, reproducible wherever CPython runs, and cheap
enough for the 1 kHz loop.
"""
from __future__ import annotations

import hashlib
import math
import random
from math import cos, log, sin, sqrt

TWO_PI = 2.0 * math.pi


def derive_seed(seed: int, *names: str) -> int:
    """A stable 31-bit seed for a named stream, independent of PYTHONHASHSEED."""
    text = ":".join([str(int(seed)), *names]).encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:4], "big") & 0x7FFFFFFF


class GaussianStream:
    """Standard normal deviates, two per Box-Muller draw."""

    __slots__ = ("_random", "_spare")

    def __init__(self, seed: int) -> None:
        self._random = random.Random(seed).random
        self._spare: float | None = None

    def pair(self) -> tuple[float, float]:
        r = sqrt(-2.0 * log(1.0 - self._random()))
        th = TWO_PI * self._random()
        return r * cos(th), r * sin(th)

    def next(self) -> float:
        spare = self._spare
        if spare is not None:
            self._spare = None
            return spare
        a, self._spare = self.pair()
        return a


class OrnsteinUhlenbeck:
    """Exactly discretised OU process with stationary std ``sigma`` and correlation time ``tau``."""

    __slots__ = ("a", "b", "value", "_normal")

    def __init__(self, sigma: float, tau: float, dt: float, normal: GaussianStream) -> None:
        self.a = math.exp(-dt / tau)
        self.b = sigma * math.sqrt(1.0 - self.a * self.a)
        self.value = 0.0
        self._normal = normal.next

    def step(self) -> float:
        self.value = self.a * self.value + self.b * self._normal()
        return self.value
