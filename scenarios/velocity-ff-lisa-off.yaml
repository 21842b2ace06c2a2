# One trial of the paper's experiment: velocity test, FF mapping (tilt to tilt), LISA off.
extends: system.yaml
name: velocity-ff-lisa-off
description: "velocity test (target 1.5 m ahead, then away at 3 m/s), FF mapping (tilt to tilt), LISA actuation off"
test: velocity
mapping: ff
lisa: off
target: {distance: 1.5, speed: 3.0}
pilot: {style: lglt}   # gain: the style's preferred one
seed: 1
