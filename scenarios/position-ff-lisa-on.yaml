# One trial of the paper's experiment: position test, FF mapping (tilt to tilt), LISA on.
extends: system.yaml
name: position-ff-lisa-on
description: "position test (target still 4 m ahead), FF mapping (tilt to tilt), LISA actuation on"
test: position
mapping: ff
lisa: on
target: {distance: 4.0}
pilot: {style: lglt}   # gain: the style's preferred one
seed: 1
