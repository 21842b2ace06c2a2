# One trial of the paper's experiment: position test, FB mapping (tilt to velocity), LISA off.
extends: system.yaml
name: position-fb-lisa-off
description: "position test (target still 4 m ahead), FB mapping (tilt to velocity), LISA actuation off"
test: position
mapping: fb
lisa: off
target: {distance: 4.0}
pilot: {style: lglt}   # gain: the style's preferred one
seed: 1
