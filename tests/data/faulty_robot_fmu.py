"""A RobotLIP that raises at a set time: to see how a run ends when an FMU fails."""
from fmus.robot_lip_fmu import RobotLIP


class FaultyRobot(RobotLIP):
    """RobotLIP that raises RuntimeError in doStep once the simulation time reaches fail_at."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("fail_at", 1.0, "s", "Simulation time at which doStep raises")

    def step(self, current_time, step_size):
        if current_time >= self.fail_at - 1e-9:
            raise RuntimeError(f"wheel motor driver fault injected at t = {current_time:.3f} s")
        return super().step(current_time, step_size)
