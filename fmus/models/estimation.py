"""State estimation over delayed senses: a steady-state Kalman filter that runs one delay late.

A person's senses report the body and the world some time ago. The filter here works on that
late timeline, as van der Kooij et al. (1999) and Kuo (2005) model it: at every update it
takes the measurement of ``n`` updates ago, advances its estimate of that moment with the
command the person gave then (the efference copy) and corrects it with its steady-state gain;
``predict`` carries the late estimate to the present through the internal model and the
commands given since,

    x_now = A^n x_late + sum_j A^(n-1-j) B u_(k-n+j),

exactly, with the n matrices A^(n-1-j) B computed once. Everything is plain Python on floats
(no numpy in the FMUs); the gains come from ``linalg.kalman_gain`` when the model is built.
"""
from __future__ import annotations

import math
from operator import mul
from typing import Sequence

from .linalg import Matrix, eye, matmul


def weber_sd(x: float, floor: float, weber: float) -> float:
    """Noise sd of a Weber channel: a floor near zero, a constant fraction of |x| above it."""
    return math.sqrt(floor * floor + (weber * x) ** 2)


def _dot(row: Sequence[float], x: Sequence[float]) -> float:
    return sum(map(mul, row, x))


class DelayedKalman:
    """Steady-state Kalman filter on measurements ``n`` updates old, with prediction to the present.

    ``gains`` may hold several gain matrices (one per noise level of a channel); ``update`` takes
    the index of the one to use. ``feedthrough`` is D in y = C x + D u (a seen quantity that the
    input moves at once, e.g. the robot's tilt under the FB mapping).
    """

    def __init__(self, a: Matrix, b: Matrix, c: Matrix, gains: list[Matrix], n: int, *,
                 x0: list[float], u0: list[float], feedthrough: Sequence[float] | None = None) -> None:
        if n < 1:
            raise ValueError("the delay must be at least one update")
        self.nx, self.nu, self.n = len(a), len(b[0]), n
        self.a = [tuple(r) for r in a]
        self.b = [tuple(r) for r in b]
        self.c = [tuple(r) for r in c]
        self.d = tuple(feedthrough) if feedthrough is not None else tuple(0.0 for _ in c)
        self.gains = [[tuple(r) for r in g] for g in gains]
        powers = [eye(self.nx)]
        for _ in range(n):
            powers.append(matmul(a, powers[-1]))
        self.a_n = [tuple(r) for r in powers[n]]
        # Row i of the prediction's input part, over the flat history (oldest command first):
        # the oldest command is the filter's own (weight 0 here), then u_(k-n) .. u_(k-1).
        m_j = [matmul(powers[n - 1 - j], b) for j in range(n)]
        self.m_rows = [tuple([0.0] * self.nu + [m_j[j][i][k] for j in range(n) for k in range(self.nu)])
                       for i in range(self.nx)]
        self.x = list(x0)                       # estimate at the late time
        self.u_hist = list(u0) * (n + 1)        # flat: u_(k-n-1) .. u_(k-1)
        self._y: list[Sequence[float]] = []
        self.innovation: list[float] = [0.0] * len(c)
        self._compile()

    def update(self, y_now: Sequence[float], gain_index: int = 0, u_then: Sequence[float] | None = None,
               u_seen: float = 0.0) -> None:
        """Take ``y_now`` into the delay line and correct the late estimate with the measurement ``n`` old.

        ``u_then`` (default: the command history's oldest) is the input over the step before that
        measurement; ``u_seen`` the input at the measurement itself, for the feedthrough.
        """
        ys = self._y
        if not ys:
            ys.extend([tuple(y_now)] * self.n)
        ys.append(tuple(y_now))
        y = ys.pop(0)
        u = self.u_hist[:self.nu] if u_then is None else u_then
        self.x, self.innovation = self._update_fns[gain_index](self.x, u, y, u_seen)

    def predict(self, inputs: Sequence[float] | None = None) -> list[float]:
        """The estimate carried to the present: ``inputs`` (default: the command history) flat,
        oldest first, ``n + 1`` commands of which the first is ignored."""
        return self._predict_fn(self.x, self.u_hist if inputs is None else inputs)

    # --- straight-line code for the two products a step needs ---------------------------------------
    # The matrices are constants once built, so each product is written out as one expression with
    # the numbers in it: several times faster than looping, and summed in the same order as a loop
    # (left to right), so the results are the loop's.
    def _compile(self) -> None:
        nx, nu = self.nx, self.nu
        xs = [f"x{i}" for i in range(nx)]
        hs = [f"h{i}" for i in range(nu * (self.n + 1))]

        def terms(row: Sequence[float], names: Sequence[str]) -> str:
            parts = [f"{c!r} * {v}" for c, v in zip(row, names) if c != 0.0]
            return " + ".join(parts) if parts else "0.0"

        src = ["def predict(x, h):",
               f"    {', '.join(xs)}, = x",
               f"    {', '.join(hs)}, = h",
               "    return [" + ", ".join(f"({terms(a, xs)}) + ({terms(m, hs)})"
                                         for a, m in zip(self.a_n, self.m_rows)) + "]"]
        ns: dict = {}
        exec("\n".join(src), ns)
        self._predict_fn = ns["predict"]
        us = [f"u{i}" for i in range(nu)]
        ps = [f"p{i}" for i in range(nx)]
        vs = [f"v{i}" for i in range(len(self.c))]
        fns = []
        for gain in self.gains:
            src = ["def update(x, u, y, us):",
                   f"    {', '.join(xs)}, = x",
                   f"    {', '.join(us)}, = u",
                   f"    {', '.join(f'y{i}' for i in range(len(self.c)))}, = y"]
            src += [f"    p{i} = ({terms(a, xs)}) + ({terms(b, us)})" for i, (a, b) in enumerate(zip(self.a, self.b))]
            src += [f"    v{j} = y{j} - ({terms(c, ps)}) - {d!r} * us" for j, (c, d) in enumerate(zip(self.c, self.d))]
            src += ["    return [" + ", ".join(f"p{i} + ({terms(g, vs)})" for i, g in enumerate(gain)) + "], "
                    f"[{', '.join(vs)}]"]
            ns = {}
            exec("\n".join(src), ns)
            fns.append(ns["update"])
        self._update_fns = fns

    def push_command(self, u: Sequence[float]) -> None:
        h = self.u_hist
        h.extend(u)
        del h[:self.nu]
