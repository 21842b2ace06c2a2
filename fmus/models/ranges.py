"""The range of every Real (and Integer) parameter of the teleop FMUs: FMI's ``min`` and ``max``.

A scenario, ``--set`` or an SSP that sets a parameter outside its range (or to NaN or an
infinity) is refused when it is checked, before anything runs, with the file, line and the
range (``orchestrator.core.structure``). The ranges are written into each FMU's
``modelDescription.xml`` (``min``/``max`` of the variable's type element), so other FMI tools
see them too, and the hardware adapters, built from the same slave classes, carry them.

Bounds are inclusive, as in FMI. A bound of ``None`` is open. They keep the models' physics
meaningful (a body has a mass, a time constant is positive); the safety limits of the devices
(LISA's force and current, ``limits.py``, which also bounds the parameters that set them) are
enforced by the models and devices themselves whatever is set.
"""
from __future__ import annotations

from typing import Optional

from dataclasses import fields

from .limits import K_HMI_SCALE_RANGE, LISA_CURRENT_LIMIT, LISA_FORCE_LIMIT
from .pilot import STYLES

Range = tuple[Optional[float], Optional[float]]

POSITIVE_TIME: Range = (1e-6, 3600.0)
"""A time constant, delay or duration: > 0 and at most an hour."""
POSITION: Range = (-100.0, 100.0)
"""A position along the track, m."""
HEIGHT: Range = (0.05, 5.0)
"""A CoM height, m (a LIP's natural frequency is sqrt(g / h))."""
MASS: Range = (0.1, 1000.0)
NOISE: Range = (0.0, 1e3)

SPRING_SCALE: Range = K_HMI_SCALE_RANGE
"""Scale of LISA's spring K_HMI (0: none); force_max caps the force whatever it is."""
LISA_FORCE: Range = (0.0, LISA_FORCE_LIMIT)
"""A force limit or cap of LISA's, N: none (0) to the actuator's rating."""
SEED: Range = (0, 2**31 - 1)
"""A noise stream's seed: FMI 2's Integer is 32-bit signed, and the derived seeds are 31-bit
(``orchestrator.core.seeds.derive_seed``); a larger one is refused, never wrapped into another's stream."""
RANGES: dict[str, dict[str, Range]] = {
    "Task": {"test": (1, 2), "distance": (0.0, 100.0), "speed": (0.0, 50.0), "countdown": (0.0, 3600.0),
             "hold": (0.0, 3600.0), "width": (1e-3, 100.0), "robot_x0": POSITION},
    "Pilot": {"mapping": (1, 2), "gain": (0.0, 1e4), "body_height": HEIGHT, "body_mass": MASS,
              "robot_height": HEIGHT, "robot_max_tilt": (0.1, 89.0), "home": POSITION,
              "gain_fb": (0.0, 1e4), "gain_ff": (0.0, 1e4), "tilt_forward": (0.0, 2.0), "tilt_back": (0.0, 2.0),
              "tilt_rate": (1e-6, 100.0), "visual_delay": (0.0, 10.0), "balance_delay": (0.0, 10.0),
              "motor_lag": POSITIVE_TIME, "fb_position_gain": (0.0, 1e4), "fb_accel_limit": (1e-6, 1e3),
              "ff_kp": (0.0, 1e4), "ff_kd": (0.0, 1e4), "balance_gain": (-1e4, 1e4), "spring_share": (0.0, 1.0),
              "lean_noise": NOISE, "cop_noise": NOISE, "noise_tau": POSITIVE_TIME, "k_hmi_scale": SPRING_SCALE,
              "force_max": LISA_FORCE, "seed": SEED},
    "HumanLIP": {"height": HEIGHT, "mass": MASS, "ankle_x": (-2.0, 2.0), "heel": (0.0, 1.0), "toe": (0.0, 1.0),
                 "lean_max": (0.0, 2.0), "lean_tau": POSITIVE_TIME, "cop_tau": POSITIVE_TIME, "com0": (-2.0, 2.0)},
    "Lisa": {"force_per_amp": (0.01, 100.0), "plant_force_per_amp": (0.01, 100.0),
             "current_limit": (0.0, LISA_CURRENT_LIMIT), "force_limit": LISA_FORCE, "rise_time": (1e-4, 1.0),
             "zeta": (0.01, 10.0), "inertia": (1e-3, 100.0),
             "viscous": (0.0, 1e3), "coulomb": (0.0, 1e3), "coulomb_velocity": (1e-6, 10.0),
             "counts_per_rev": (1, 1 << 24), "transmission": (1e-3, 1e5), "loadcell_noise": NOISE,
             "force_offset": (-LISA_FORCE_LIMIT, LISA_FORCE_LIMIT), "seed": SEED},
    "Forceplate": {"cell_noise": NOISE, "fz_min": (0.0, 1e4), "seed": SEED},
    "Mapping": {"mode": (1, 2), "gain": (0.0, 1e4), "zeta": (0.0, 10.0), "human_height": HEIGHT,
                "robot_height": HEIGHT, "robot_max_tilt": (0.1, 89.0), "force_max": LISA_FORCE,
                "k_hmi_scale": SPRING_SCALE},
    "RobotLIP": {"mass": MASS, "height": HEIGHT, "max_tilt": (0.1, 89.0), "x0": POSITION, "v0": (-50.0, 50.0)},
    "Bench": {"repeats": (0, 10_000), "rest": (0.0, 3600.0), "hold": (0.0, 3600.0), "lead": (0.0, 3600.0),
              "fixed_x": (-2.0, 2.0), "chirp_amplitude": (0.0, 1.0), "chirp_f0": (0.0, 500.0),
              "chirp_f1": (0.0, 500.0), "chirp_duration": POSITIVE_TIME, "chirp_taper": (0.0, 3600.0),
              "lateral": (0.0, 1e4), "load_radius": (0.0, 2.0)},
}
"""Per FMU (the slave class's name), per parameter: (min, max)."""


def _ofc_ranges() -> dict[str, Range]:
    """The OFC pilot's parameters: their registered plausible ranges (docs/preregistration.md, ``OfcStyle``);
    a relative range's factors taken on the smallest and the largest of the styles' values."""
    out: dict[str, Range] = {}
    for f in fields(next(iter(STYLES.values()))):
        if "range" not in f.metadata:
            continue
        lo, hi = f.metadata["range"]
        if f.metadata.get("relative"):
            values = [getattr(style, f.name) for style in STYLES.values()]
            lo, hi = lo * min(values), hi * max(values)
        out[f.name] = (float(lo), float(hi))
    return out


RANGES["Pilot"].update(_ofc_ranges())


def parameter_range(model: str, name: str) -> Range:
    """(min, max) of a parameter, (None, None) when it has none."""
    return RANGES.get(model, {}).get(name, (None, None))
