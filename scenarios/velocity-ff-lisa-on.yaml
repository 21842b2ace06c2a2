# One trial of the paper's experiment: velocity test, FF mapping (tilt to tilt), LISA on.
extends: system.yaml
name: velocity-ff-lisa-on
description: "velocity test (target 1.5 m ahead, then away at 3 m/s), FF mapping (tilt to tilt), LISA actuation on"
test: velocity
mapping: ff
lisa: on
target: {distance: 1.5, speed: 3.0}
pilot: {style: lglt}   # gain: the style's preferred one
seed: 1
