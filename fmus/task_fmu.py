"""Task FMU: the experiment, position or velocity test (paper sec. IV, MODEL.md section 9)."""
from __future__ import annotations

from fmus.base import TeleopSlave
from fmus.models.task import POSITION, TrialTask


class Task(TeleopSlave):
    """Target tracking trial: countdown, target motion, in-target hold timer, completion time."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("test", POSITION, None, "1 = position test (target still), 2 = velocity test (target moves away)")
        self.parameter("distance", 4.0, "m", "Target distance ahead of the robot at start (paper: 3-5 m, 1-2 m)")
        self.parameter("speed", 3.0, "m/s", "Velocity test: target speed after the countdown (paper: 2-4 m/s)")
        self.parameter("countdown", 3.0, "s", "Countdown before the robot may move (paper: 3 s)")
        self.parameter("hold", 3.0, "s", "Time the robot CoM must stay inside the target (paper: 3 s)")
        self.parameter("width", 0.5, "m", "Target width along x (assumption: the paper gives none)")
        self.parameter("robot_x0", 0.0, "m", "Robot start position the distance counts from")
        self.input("robot_x", 0.0, "m", "Robot CoM, world frame")
        self.output("target_x", "m", "Target centre, world frame", init_deps=("distance", "robot_x0"))
        self.output("countdown_left", "s", "Time left on the countdown", init_deps=("countdown",))
        self.output("hold_time", "s", "Time the robot has been inside the target without a break", init_deps=())
        self.output("completion_time", "s", "Time from the end of the countdown to completion (0 until done)",
                    init_deps=())
        self.output("running", None, "True once the countdown is over", kind="Boolean")
        self.output("inside", None, "True while the robot CoM is inside the target", kind="Boolean")
        self.output("done", None, "True once the robot has held inside the target for `hold`", kind="Boolean")

    def build_model(self, dt: float) -> None:
        self.model = TrialTask(dt, test=self.test, distance=self.distance, speed=self.speed,
                               countdown=self.countdown, hold=self.hold, width=self.width,
                               robot_x0=self.robot_x0)

    def step(self, current_time: float, step_size: float) -> bool:
        self.model.step(self.robot_x)
        self.publish()
        return True

    def publish(self) -> None:
        m = self.model
        self.target_x, self.countdown_left = m.target_x, m.countdown_left()
        self.hold_time = m.hold_ticks * m.dt
        self.completion_time = m.completion_time
        self.running, self.inside, self.done = m.running, m.inside, m.done
