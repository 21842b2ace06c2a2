"""Physics of each FMU against MODEL.md, on the slave classes themselves (no FMI, fast)."""
from __future__ import annotations

import math
import random

import pytest
from scipy.integrate import solve_ivp

from fmus.forceplate_fmu import Forceplate
from fmus.human_lip_fmu import HumanLIP
from fmus.lisa_fmu import Lisa
from fmus.mapping_fmu import Mapping
from fmus.models.lip import lip_exact, natural_frequency
from fmus.models.mapping import FF
from fmus.pilot_fmu import Pilot
from fmus.robot_lip_fmu import RobotLIP

DT = 1e-3


def started(slave_class, **params):
    """A slave instance with parameters set, initialised as a master would."""
    s = slave_class(instance_name="test")
    for k, v in params.items():
        setattr(s, k, v)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def test_robot_lip_is_the_exact_lip_solution():
    """Against the ODE xdd = w^2 (x - p), integrated independently, with a CoP away from 0 (so the sign of
    x - p matters) inside the tilt band."""
    robot = started(RobotLIP, x0=0.02, v0=0.05)
    w, p = natural_frequency(0.5), -0.03
    robot.cop_cmd = p
    for k in range(1, 301):
        robot.do_step((k - 1) * DT, DT)
        if k in (1, 150, 300):
            sol = solve_ivp(lambda t, y: [y[1], w * w * (y[0] - p)], (0, k * DT), [0.02, 0.05],
                            rtol=1e-12, atol=1e-14)
            assert robot.x == pytest.approx(sol.y[0, -1], rel=1e-9)
            assert robot.v == pytest.approx(sol.y[1, -1], rel=1e-9)
    assert not robot.saturated and robot.cop == p


def test_external_force_enters_as_a_cop_shift():
    human = started(HumanLIP, lean_enabled=False, cop_tau=0.0)
    w, m, f = natural_frequency(1.0), 70.0, 30.0
    human.cop_cmd, human.lean_cmd, human.lisa_force = 0.0, 0.0, f
    for k in range(200):
        human.do_step(k * DT, DT)
    x, v = lip_exact(0.0, 0.0, -f / (m * w * w), w, 0.2)
    assert human.com == pytest.approx(x, rel=1e-12)
    assert human.com_vel == pytest.approx(v, rel=1e-12)


def test_robot_cop_is_clamped_at_20_degrees():
    robot = started(RobotLIP)
    band = 0.5 * math.tan(math.radians(20.0))
    for cmd in (5.0, -5.0):
        robot.cop_cmd = cmd
        robot.do_step(0.0, DT)
        assert robot.saturated
        assert abs(robot.cop - robot.model.x) <= band + 1e-12  # applied CoP stays in the band
    robot = started(RobotLIP)
    robot.cop_cmd = robot.x + 0.1   # inside the band: applied as commanded
    robot.do_step(0.0, DT)
    assert not robot.saturated and robot.cop == pytest.approx(0.1, rel=1e-12)


def _largest_tilt_over_the_step(x0: float, v0: float, p: float) -> float:
    w = natural_frequency(0.5)
    return max(abs(lip_exact(x0, v0, p, w, DT * k / 50)[0] - p) for k in range(51))


def test_robot_tilt_limit_holds_over_the_whole_step():
    """The band |x - p| <= h tan 20 deg holds at the end of the step too, not only where it starts."""
    band = 0.5 * math.tan(math.radians(20.0))
    robot = started(RobotLIP)           # at rest, asked to tilt far back: the step ends on the band
    robot.cop_cmd = 1.0
    robot.do_step(0.0, DT)
    assert robot.saturated
    assert robot.x - robot.cop == pytest.approx(-band, rel=1e-12)
    assert robot.tilt_deg == pytest.approx(-20.0, rel=1e-12)
    rng = random.Random(7)
    for _ in range(300):                # moving states near the edge, any command
        x0, v0 = rng.uniform(-1.0, 1.0), rng.uniform(-4.0, 4.0)
        robot = started(RobotLIP, x0=x0, v0=v0)
        robot.cop_cmd = x0 + rng.choice((-1.0, 1.0)) * rng.uniform(0.9 * band, 3.0 * band)
        robot.do_step(0.0, DT)
        assert _largest_tilt_over_the_step(x0, v0, robot.cop) <= band * (1 + 1e-12)
        assert abs(robot.tilt_deg) <= 20.0 * (1 + 1e-12)


def test_fb_mapping_gives_critically_damped_error_dynamics():
    """Constant human tilt d: xd_cmd = K d, and e = x_cmd - x_R obeys e'' + 2 w e' + w^2 e = 0."""
    k_fb, d = 10.0, 0.01
    mapping = started(Mapping, mode=1, gain=k_fb)
    robot = started(RobotLIP)
    w = natural_frequency(0.5)
    mapping.back_x_measured, mapping.cop_x_measured = d, 0.0
    errors = []
    for k in range(3000):
        mapping.robot_x, mapping.robot_v = robot.x, robot.v
        mapping.do_step(k * DT, DT)
        errors.append(mapping.pos_cmd - robot.x)
        robot.cop_cmd = mapping.cop_cmd
        robot.do_step(k * DT, DT)
        assert not robot.saturated
    # critically damped from e(0) = 0, e'(0) = K d: e(t) = K d t exp(-w t), peak K d / (e w);
    # the 1 kHz zero-order hold costs under 1 % of the peak (zeta = 0.9 or 1.1 would miss by > 5 %)
    peak_value = k_fb * d / (math.e * w)
    for k in range(0, 3000, 50):
        t = k * DT
        assert errors[k] == pytest.approx(k_fb * d * t * math.exp(-w * t), abs=0.01 * peak_value)
    assert min(errors) >= -0.01 * peak_value       # no overshoot through zero, beyond the hold's 0.6 %
    peak = max(range(len(errors)), key=errors.__getitem__) * DT
    assert peak == pytest.approx(1.0 / w, abs=0.01)   # the peak of t e^{-wt} is at 1/w


def test_ff_mapping_synchronises_tilts():
    rng = random.Random(3)
    for _ in range(50):
        k_ff, h_h, h_r = rng.uniform(0.5, 5), rng.uniform(0.8, 1.2), rng.uniform(0.3, 0.7)
        m = started(Mapping, mode=FF, gain=k_ff, human_height=h_h, robot_height=h_r)
        m.back_x_measured, m.cop_x_measured, m.robot_x, m.robot_v = (rng.uniform(-1, 1) for _ in range(4))
        m.do_step(0.0, DT)
        assert (m.robot_x - m.cop_cmd) / h_r == pytest.approx(k_ff * (m.back_x_measured - m.cop_x_measured) / h_h, rel=1e-12)


def test_k_hmi_gives_100_n_at_a_20_degree_human_tilt():
    for h_h in (0.9, 1.0, 1.1):
        m = started(Mapping, lisa=True, human_height=h_h)
        m.back_x_measured, m.cop_x_measured = h_h * math.tan(math.radians(20.0)), 0.0
        m.do_step(0.0, DT)
        assert m.force_cmd == pytest.approx(-100.0, rel=1e-12)   # pushes back against the forward tilt
        assert m.k_hmi == pytest.approx(100.0 / (h_h * math.tan(math.radians(20.0))), rel=1e-12)
    assert started(Mapping).k_hmi == pytest.approx(274.7, abs=0.1)
    off = started(Mapping, lisa=False)
    off.back_x_measured = 0.3
    off.do_step(0.0, DT)
    assert off.force_cmd == 0.0


@pytest.mark.parametrize("amplitude", [20.0, -20.0, 60.0, -60.0, 100.0, -100.0])
def test_lisa_step_reaches_100_percent_within_10_ms(amplitude):
    lisa = started(Lisa, loadcell_noise=0.0, coulomb=0.0, viscous=0.0)
    lisa.back_x = 0.0           # end-effector fixed to the frame
    lisa.force_cmd = amplitude
    forces = []
    for k in range(400):
        lisa.do_step(k * DT, DT)
        forces.append(lisa.force_measured)
    final = forces[-1]
    assert abs(final - amplitude) < 0.03 * abs(amplitude)      # a few newtons of steady-state error
    first = next(k for k, f in enumerate(forces) if abs(f) >= abs(final) - 1e-9)
    assert (first + 1) * DT <= 0.010


def test_lisa_force_never_exceeds_100_n():
    rng = random.Random(7)
    lisa = started(Lisa, loadcell_noise=0.0)
    lisa.back_x = 0.0
    peak = 0.0
    for k in range(20000):
        if k % 50 == 0:
            lisa.force_cmd = rng.choice([1000.0, -1000.0, 150.0, -150.0, 100.0, -100.0, rng.uniform(-500, 500)])
        lisa.do_step(k * DT, DT)
        peak = max(peak, abs(lisa.actuator_force), abs(lisa.force))
    assert 99.0 < peak <= 100.0
    assert abs(lisa.current_cmd) <= 35.0


def test_forceplate_reconstructs_the_cop_within_1_mm_under_700_n():
    plate = started(Forceplate, seed=11)
    worst = 0.0
    for i in range(-6, 7):
        for j in range(-6, 7):
            cop_x, cop_y = 0.02 * i, 0.02 * j
            plate.cop_x, plate.cop_y, plate.grf_x, plate.grf_z = cop_x, cop_y, 25.0 * (i / 6), 700.0
            plate.do_step(0.0, DT)
            worst = max(worst, math.hypot(plate.cop_x_measured - cop_x, plate.cop_y_measured - cop_y))
    assert worst < 1e-3
    assert plate.fz == pytest.approx(-700.0, abs=3.0)
    assert sum([plate.cell_1, plate.cell_2, plate.cell_3, plate.cell_4, plate.cell_5, plate.cell_6]) < 0  # legs in compression


def test_state_lives_on_the_instance():
    """Two instances stepped in turn, with different inputs, each end as it would alone."""
    a, b = started(RobotLIP, x0=0.01), started(RobotLIP, x0=0.01)
    a.cop_cmd, b.cop_cmd = 0.0, 0.02
    for k in range(100):
        a.do_step(k * DT, DT)
        b.do_step(k * DT, DT)
    w = natural_frequency(0.5)
    assert a.x == pytest.approx(lip_exact(0.01, 0.0, 0.0, w, 0.1)[0], rel=1e-12)
    assert b.x == pytest.approx(lip_exact(0.01, 0.0, 0.02, w, 0.1)[0], rel=1e-12)
    assert a.x > 0.01 > b.x
    p1, p2, p3 = (started(Pilot, seed=s) for s in (5, 5, 6))
    for p in (p1, p2, p3):
        p.countdown = 0.0
        p.target_x = 4.0
        for k in range(500):
            p.do_step(k * DT, DT)
    assert (p1.cop_cmd, p1.lean_cmd) == (p2.cop_cmd, p2.lean_cmd)
    assert p1.cop_cmd != p3.cop_cmd


def test_human_falls_when_the_dcm_leaves_the_feet():
    human = started(HumanLIP)
    human.cop_cmd, human.lean_cmd, human.lisa_force = 0.0, 0.0, 200.0   # a hard shove forward
    for k in range(2000):
        human.do_step(k * DT, DT)
        if human.fallen:
            break
    assert human.fallen
    still = started(HumanLIP)
    for k in range(2000):
        still.do_step(k * DT, DT)
    assert not still.fallen


def test_lisa_starts_where_the_body_is():
    """The carriage starts at its back_x input, not at a start value of its own: a body 1 cm off the
    HMI's zero feels LISA's friction only, not the -13 kN a start mismatch once gave."""
    lisa = Lisa(instance_name="test")
    lisa.enter_initialization_mode()
    lisa.back_x = 0.01              # the initial exchange: human.back_x -> lisa.back_x
    lisa.exit_initialization_mode()
    assert lisa.back_x_measured == pytest.approx(0.01, abs=1e-4)
    for k in range(3):
        lisa.do_step(k * DT, DT)
        assert abs(lisa.force) < 1.0


def test_a_slave_refuses_a_changed_step_size():
    robot = started(RobotLIP)
    robot.do_step(0.0, DT)
    robot.do_step(DT, (2 * DT) - DT + 1e-19)      # a difference of doubles: the same step
    robot.do_step(2 * DT, DT * (1 + 5e-10))
    # refused: a message of its own and False (fmi2Discard), not an exception (tests/test_fmu_logging.py)
    assert robot.do_step(3 * DT, 2 * DT) is False and "fixed step of 0.001 s" in robot.log_queue[-1].msg
    assert robot.do_step(3 * DT, DT * (1 + 1e-8)) is False and "got 0.00100000001 s" in robot.log_queue[-1].msg


def test_the_body_stands_on_the_cop_of_the_steps_start():
    """Zero-order hold: over a step the body's CoP is the one it had when the step began (what the
    forceplate measured); it moves towards the command through its lag for the next step."""
    human = started(HumanLIP, lean_enabled=False, cop_tau=0.04, com0=0.0)
    w = natural_frequency(1.0)
    human.cop_cmd, human.lean_cmd, human.lisa_force = 0.05, 0.0, 0.0
    cop, com, vel = human.cop, human.com, human.com_vel
    for k in range(5):
        human.do_step(k * DT, DT)
        com, vel = lip_exact(com, vel, cop, w, DT)
        assert human.com == pytest.approx(com, rel=1e-12, abs=1e-15)
        assert human.com_vel == pytest.approx(vel, rel=1e-12, abs=1e-15)
        cop = cop + (1.0 - math.exp(-DT / 0.04)) * (0.05 - cop)
        assert human.cop == pytest.approx(cop, rel=1e-12)


def test_every_range_names_a_parameter_whose_default_lies_in_it():
    """fmus/models/ranges.py is a table beside the slaves: a renamed parameter must not lose its range."""
    import importlib

    from fmus import FMU_MODULES
    from fmus.models.ranges import RANGES

    assert set(RANGES) <= set(FMU_MODULES)
    for model, ranges in RANGES.items():
        slave = getattr(importlib.import_module(f"fmus.{FMU_MODULES[model]}"), model)(instance_name="t")
        for name, (low, high) in ranges.items():
            port = slave.ports.get(name)
            assert port is not None and port.causality == "parameter", (model, name)
            assert port.type in ("Real", "Integer"), (model, name)
            assert (low is None or low <= port.start) and (high is None or port.start <= high), (model, name)
