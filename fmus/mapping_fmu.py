"""Mapping FMU: FB / FF teleoperation mappings and the force-feedback mapping (paper sec. III)."""
from __future__ import annotations

import math

from fmus.base import TeleopSlave
from fmus.models.limits import (
    HUMAN_HEIGHT,
    K_HMI_SCALE,
    LISA_FORCE_LIMIT,
    MAPPING_GAIN,
    ROBOT_HEIGHT,
    ROBOT_MAX_TILT,
)
from fmus.models.mapping import FB, TeleopMapping, default_k_hmi, k_hmi_scale


class Mapping(TeleopSlave):
    """Maps the measured human tilt to the robot CoP (FB: tilt to velocity, FF: tilt to tilt) and to LISA's spring force."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # Not named "mapping": as mapping.mapping (the component's usual name) OMSimulator's Python API took the
        # parameter for the component and crashed; no tool confuses "mode" with a component of the system.
        self.parameter("mode", FB, None, "Teleoperation mapping: 1 = FB (tilt to velocity), 2 = FF (tilt to tilt)")
        self.parameter("gain", MAPPING_GAIN, None, "Mapping gain: K_FB in (m/s)/m for FB, K_FF (dimensionless) for FF")
        self.parameter("zeta", 1.0, "1", "Damping ratio of the robot's FB controller (paper: 1)")
        self.parameter("human_height", HUMAN_HEIGHT, "m", "Human LIP height h_H (navel height)")
        self.parameter("robot_height", ROBOT_HEIGHT, "m", "Robot LIP height h_R")
        self.parameter("robot_max_tilt", ROBOT_MAX_TILT, "deg",
                       "Robot tilt limit; K_HMI gives force_max at this human tilt")
        self.parameter("lisa", False, None, "LISA on: command the force-feedback spring force; off: command zero")
        self.parameter("force_max", LISA_FORCE_LIMIT, "N",
                       "LISA's maximum force, reached at robot_max_tilt of human tilt")
        self.parameter("k_hmi_scale", K_HMI_SCALE, "1",
                       "Scale of LISA's spring K_HMI (>= 0; 0: no spring); force_max still caps the force")
        self.calculated_parameter("k_hmi", "N/m", "Spring stiffness K_HMI = k_hmi_scale force_max / "
                                                  "(h_H tan(robot_max_tilt))",
                                  init_deps=("human_height", "robot_max_tilt", "force_max", "k_hmi_scale"))
        self.input("back_x_measured", 0.0, "m", "x_H as LISA measures it: the person's back at CoM height, HMI frame")
        self.input("cop_x_measured", 0.0, "m", "Human CoP p_H as the forceplate measures it, HMI frame")
        self.input("robot_x", 0.0, "m", "Robot CoM x_R, world frame")
        self.input("robot_v", 0.0, "m/s", "Robot CoM velocity")
        deps = ("robot_x",)
        self.output("cop_cmd", "m", "Robot CoP command p_R, world frame", init_deps=deps)
        self.output("force_cmd", "N", "Force LISA is to apply to the human, + forward", init_deps=())
        self.output("tilt", "m", "Measured human tilt d_H = x_H - p_H", init_deps=("back_x_measured", "cop_x_measured"))
        self.output("tilt_deg", "deg", "Measured human tilt angle atan(d_H / h_H)",
                    init_deps=("back_x_measured", "cop_x_measured", "human_height"))
        self.output("vel_cmd", "m/s", "FB: velocity command K_FB d_H (0 under FF)", init_deps=())
        self.output("pos_cmd", "m", "FB: position command, the integral of vel_cmd (x_R under FF)", init_deps=deps)

    def build_model(self, dt: float) -> None:
        # x * 1.0 is x for every float (-0.0, inf and NaN included): the default scale keeps today's bytes.
        self.k_hmi = default_k_hmi(self.human_height, self.force_max, self.robot_max_tilt) * k_hmi_scale(
            self.k_hmi_scale, "mapping.k_hmi_scale")
        self.model = TeleopMapping(dt, mapping=self.mode, k_fb=self.gain, k_ff=self.gain, zeta=self.zeta,
                                   human_height=self.human_height, robot_height=self.robot_height,
                                   lisa=self.lisa, k_hmi=self.k_hmi,
                                   force_max=self.force_max)
        self.model.cop_cmd = self.robot_x

    def step(self, current_time: float, step_size: float) -> bool:
        self.model.step(self.back_x_measured, self.cop_x_measured, self.robot_x, self.robot_v)
        self.publish()
        return True

    def publish(self) -> None:
        m = self.model
        self.cop_cmd, self.force_cmd, self.tilt = m.cop_cmd, m.force_cmd, m.tilt
        self.tilt_deg = math.degrees(math.atan(m.tilt / self.human_height))
        self.vel_cmd = m.xd_cmd
        self.pos_cmd = m.x_cmd if m.x_cmd is not None else self.robot_x
