# One trial of the paper's experiment: velocity test, FB mapping (tilt to velocity), LISA on.
extends: system.yaml
name: velocity-fb-lisa-on
description: "velocity test (target 1.5 m ahead, then away at 3 m/s), FB mapping (tilt to velocity), LISA actuation on"
test: velocity
mapping: fb
lisa: on
target: {distance: 1.5, speed: 3.0}
pilot: {style: lglt}   # gain: the style's preferred one
seed: 1
