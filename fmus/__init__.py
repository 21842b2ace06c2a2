"""The seven FMUs of the teleoperation loop, and the Bench of the HMI's own tests: one
pythonfmu slave class per module.

``models/`` holds the physics as plain Python (shared with the hardware
emulators); ``base.py`` the slave base class; ``build.py`` turns the slave
modules into .fmu files, reproducibly and cached.
"""

FMU_MODULES: dict[str, str] = {
    "Task": "task_fmu",
    "Pilot": "pilot_fmu",
    "HumanLIP": "human_lip_fmu",
    "Lisa": "lisa_fmu",
    "Forceplate": "forceplate_fmu",
    "Mapping": "mapping_fmu",
    "RobotLIP": "robot_lip_fmu",
    "Bench": "bench_fmu",
}
"""FMU (model identifier) -> slave module in this package."""
