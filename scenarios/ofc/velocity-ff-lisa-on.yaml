# The shipped velocity / FF / LISA on combination with the OFC pilot (issue 11, docs/preregistration.md).
extends: ../velocity-ff-lisa-on.yaml
name: ofc-velocity-ff-lisa-on
parameters: {pilot.model: ofc, pilot.lisa_on: true}
