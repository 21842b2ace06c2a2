# One trial of the paper's experiment: position test, FB mapping (tilt to velocity), LISA on.
extends: system.yaml
name: position-fb-lisa-on
description: "position test (target still 4 m ahead), FB mapping (tilt to velocity), LISA actuation on"
test: position
mapping: fb
lisa: on
target: {distance: 4.0}
pilot: {style: lglt}   # gain: the style's preferred one
seed: 1
