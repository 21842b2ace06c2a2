# One trial of the paper's experiment: position test, FF mapping (tilt to tilt), LISA off.
extends: system.yaml
name: position-ff-lisa-off
description: "position test (target still 4 m ahead), FF mapping (tilt to tilt), LISA actuation off"
test: position
mapping: ff
lisa: off
target: {distance: 4.0}
pilot: {style: lglt}   # gain: the style's preferred one
seed: 1
