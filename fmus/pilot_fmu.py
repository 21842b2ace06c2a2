"""Pilot FMU: the synthetic human operator (MODEL.md sections 8 and 11)."""
from __future__ import annotations

from dataclasses import fields

from fmus.base import TeleopSlave
from fmus.models.mapping import FB
from fmus.models.pilot import Pilot as PilotModel
from fmus.models.pilot import PilotStyle


class Pilot(TeleopSlave):
    """Synthetic subject: sees the task display after a reaction delay, decides a robot motion, and leans and balances its body to command it."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("mapping", FB, None, "Mapping the subject drives: 1 = FB, 2 = FF")
        self.parameter("gain", 24.0, None, "Mapping gain in use: K_FB in (m/s)/m or K_FF")
        self.parameter("body_height", 1.0, "m", "The subject's CoM height h_H")
        self.parameter("body_mass", 70.0, "kg", "The subject's mass m_H")
        self.parameter("robot_height", 0.5, "m", "Robot LIP height, to read its tilt as acceleration")
        self.parameter("robot_max_tilt", 20.0, "deg", "Robot tilt limit, bounds the FF acceleration asked for")
        self.parameter("home", 0.0, "m", "Where the subject keeps its CoM at rest, HMI frame")
        self.parameter("seed", 0, None, "Seed of the motor noise")
        for f in fields(PilotStyle):
            self.parameter(f.name, float(f.default), f.metadata["unit"], f"Style: {f.metadata['doc']}")
        self.input("robot_x", 0.0, "m", "Display: robot CoM")
        self.input("robot_cop", 0.0, "m", "Display: robot CoP")
        self.input("target_x", 0.0, "m", "Display: target centre")
        self.input("countdown", 0.0, "s", "Display: countdown left")
        self.input("com", 0.0, "m", "Felt: own whole-body CoM, HMI frame")
        self.input("com_vel", 0.0, "m/s", "Felt: own CoM velocity")
        self.input("cop", 0.0, "m", "Felt: own CoP under the feet")
        self.input("force", 0.0, "N", "Felt: LISA's force on the body, + forward")
        self.output("cop_cmd", "m", "CoP asked of the feet, HMI frame", init_deps=("home",))
        self.output("lean_cmd", "m", "Posture lean asked for", init_deps=())
        self.output("tilt_des", "m", "Tilt the subject wants to command", init_deps=())
        self.output("vel_des", "m/s", "FB: robot velocity the subject wants (0 under FF)", init_deps=())

    def build_model(self, dt: float) -> None:
        style = PilotStyle(**{f.name: getattr(self, f.name) for f in fields(PilotStyle)})
        self.model = PilotModel(dt, style, mapping=self.mapping, gain=self.gain, body_height=self.body_height,
                                body_mass=self.body_mass, robot_height=self.robot_height,
                                robot_max_tilt_deg=self.robot_max_tilt, home=self.home, seed=self.seed)

    def step(self, current_time: float, step_size: float) -> bool:
        self.model.step(self.robot_x, self.robot_cop, self.target_x, self.countdown,
                        self.com, self.com_vel, self.cop, self.force)
        self.publish()
        return True

    def publish(self) -> None:
        m = self.model
        self.cop_cmd, self.lean_cmd, self.tilt_des, self.vel_des = m.cop_cmd, m.lean_cmd, m.tilt_des, m.v_des
