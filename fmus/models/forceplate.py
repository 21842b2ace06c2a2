"""The forceplate: a static Stewart-platform sensor (paper sec. II-B, MODEL.md section 6).

Six legs, each with a uniaxial load cell, join a rigid hexagonal platform to
the base. The platform cannot move, so the wrench on it is a constant linear
map of the six leg forces: wrench = J^-T f. The paper gives no geometry; the
one here is an assumption (platform radius 0.25 m, base radius 0.30 m,
height 0.10 m, legs in the usual zig-zag), chosen well conditioned.

Frames: origin at the centre of the platform's top surface, x forward, z up.
The wrench is the one the subject exerts on the plate, so CoP_x = -M_y / F_z,
CoP_y = M_x / F_z (gated on |F_z| above a threshold).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from .linalg import Matrix, inverse
from .noise import GaussianStream

PLATFORM_RADIUS = 0.25
BASE_RADIUS = 0.30
HEIGHT = 0.10
PLATFORM_JOINT_DEPTH = 0.02
"""The platform's leg joints sit this far below the top surface, m."""
HALF_ANGLE_PLATFORM_DEG = 15.0
HALF_ANGLE_BASE_DEG = 15.0


def leg_geometry() -> tuple[list[tuple[float, float, float]], list[tuple[float, float, float]]]:
    """Platform and base joint positions of the six legs, m."""
    platform, base = [], []
    for k in range(3):
        for sign in (-1.0, 1.0):
            # Base pairs sit at 0/120/240 deg, platform pairs at 60/180/300 deg; leg i
            # joins neighbouring corners so the legs zig-zag round the hexagon.
            b_ang = math.radians(120.0 * k + sign * HALF_ANGLE_BASE_DEG)
            p_ang = math.radians(120.0 * k + sign * (60.0 - HALF_ANGLE_PLATFORM_DEG))
            base.append((BASE_RADIUS * math.cos(b_ang), BASE_RADIUS * math.sin(b_ang),
                         -PLATFORM_JOINT_DEPTH - HEIGHT))
            platform.append((PLATFORM_RADIUS * math.cos(p_ang), PLATFORM_RADIUS * math.sin(p_ang),
                             -PLATFORM_JOINT_DEPTH))
    return platform, base


def nominal_wrench_matrix() -> Matrix:
    """J^-T of the nominal geometry: column i is leg i's unit wrench [u; r x u] (u from base to platform)."""
    platform, base = leg_geometry()
    cols = []
    for (px, py, pz), (bx, by, bz) in zip(platform, base):
        ux, uy, uz = px - bx, py - by, pz - bz
        n = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / n, uy / n, uz / n
        # A leg in tension (positive reading) pulls the platform towards the base with
        # force -f u; in equilibrium the external wrench is then sum_i f_i [u_i; r_i x u_i].
        fx, fy, fz = ux, uy, uz
        cols.append([fx, fy, fz, py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx])
    return [[cols[j][i] for j in range(6)] for i in range(6)]


def load_wrench_matrix(path: str | Path) -> Matrix:
    """J^-T from a calibration file written by ``teleop calibrate forceplate``."""
    data = json.loads(Path(path).read_text())
    matrix = data["wrench_matrix"]
    if len(matrix) != 6 or any(len(row) != 6 for row in matrix):
        raise ValueError(f"{path}: 'wrench_matrix' must be 6 x 6")
    return [[float(v) for v in row] for row in matrix]


def subject_wrench(cop_x: float, cop_y: float, grf_x: float, grf_z: float, grf_y: float = 0.0) -> list[float]:
    """Wrench the subject exerts on the plate: minus the ground reaction, applied at the CoP."""
    fx, fy, fz = -grf_x, -grf_y, -grf_z
    return [fx, fy, fz, cop_y * fz, -cop_x * fz, cop_x * fy - cop_y * fx]


def cop_from_wrench(w: list[float], fz_min: float) -> tuple[float, float]:
    """CoP on the top surface from a wrench, m; (0, 0) while |F_z| < fz_min (nobody on the plate)."""
    fz = w[2]
    if -fz_min < fz < fz_min:
        return 0.0, 0.0
    return -w[4] / fz, w[3] / fz


class ForceplateSensor:
    """Six noisy load cells and the wrench and CoP reconstructed from them.

    ``true_matrix`` is the plate as built (it turns the subject's wrench into
    cell forces), ``estimate_matrix`` the J^-T the software believes (nominal,
    or from a calibration). The products are written out by hand because this
    runs at 1 kHz and loops cost more than the arithmetic.
    """

    def __init__(self, *, true_matrix: Matrix, estimate_matrix: Matrix, cell_noise: float,
                 fz_min: float, seed: int) -> None:
        inv = inverse(true_matrix)
        self._cells_from = tuple(row[k] for row in inv for k in range(6))
        self._rows = tuple(v for row in estimate_matrix for v in row)
        self.cell_noise = cell_noise
        self.fz_min = fz_min
        self._pair = GaussianStream(seed).pair
        self.cells = (0.0,) * 6
        self.wrench = (0.0,) * 6
        self.cop_x = self.cop_y = 0.0

    def measure(self, cop_x: float, cop_y: float, grf_x: float, grf_z: float, grf_y: float = 0.0) -> None:
        """Cells, wrench and CoP for a subject at (cop_x, cop_y) with ground reaction (grf_x, grf_y, grf_z)."""
        fx, fy, fz = -grf_x, -grf_y, -grf_z
        mx, my, mz = cop_y * fz, -cop_x * fz, cop_x * fy - cop_y * fx
        (a0, g0, b0, c0, d0, e0, a1, g1, b1, c1, d1, e1, a2, g2, b2, c2, d2, e2,
         a3, g3, b3, c3, d3, e3, a4, g4, b4, c4, d4, e4, a5, g5, b5, c5, d5, e5) = self._cells_from
        f0 = a0 * fx + g0 * fy + b0 * fz + c0 * mx + d0 * my + e0 * mz
        f1 = a1 * fx + g1 * fy + b1 * fz + c1 * mx + d1 * my + e1 * mz
        f2 = a2 * fx + g2 * fy + b2 * fz + c2 * mx + d2 * my + e2 * mz
        f3 = a3 * fx + g3 * fy + b3 * fz + c3 * mx + d3 * my + e3 * mz
        f4 = a4 * fx + g4 * fy + b4 * fz + c4 * mx + d4 * my + e4 * mz
        f5 = a5 * fx + g5 * fy + b5 * fz + c5 * mx + d5 * my + e5 * mz
        s = self.cell_noise
        if s > 0.0:
            pair = self._pair
            n0, n1 = pair()
            n2, n3 = pair()
            n4, n5 = pair()
            f0 += s * n0
            f1 += s * n1
            f2 += s * n2
            f3 += s * n3
            f4 += s * n4
            f5 += s * n5
        self.cells = (f0, f1, f2, f3, f4, f5)
        r = self._rows
        self.wrench = w = (
            r[0] * f0 + r[1] * f1 + r[2] * f2 + r[3] * f3 + r[4] * f4 + r[5] * f5,
            r[6] * f0 + r[7] * f1 + r[8] * f2 + r[9] * f3 + r[10] * f4 + r[11] * f5,
            r[12] * f0 + r[13] * f1 + r[14] * f2 + r[15] * f3 + r[16] * f4 + r[17] * f5,
            r[18] * f0 + r[19] * f1 + r[20] * f2 + r[21] * f3 + r[22] * f4 + r[23] * f5,
            r[24] * f0 + r[25] * f1 + r[26] * f2 + r[27] * f3 + r[28] * f4 + r[29] * f5,
            r[30] * f0 + r[31] * f1 + r[32] * f2 + r[33] * f3 + r[34] * f4 + r[35] * f5)
        fz_m = w[2]
        if -self.fz_min < fz_m < self.fz_min:
            self.cop_x = self.cop_y = 0.0
        else:
            self.cop_x, self.cop_y = -w[4] / fz_m, w[3] / fz_m
