# Hardware in the loop, no hardware needed: the position test with FB mapping and LISA on, with LISA
# and the forceplate behind their UDP adapters, served by the emulators (both with default options):
#   teleop emulate lisa &  teleop emulate forceplate &  teleop run scenarios/hil-position-fb-emulated.yaml
# A person stands on the devices, so Pilot and HumanLIP leave the system (their connections go with
# them); the emulated person watches the task display feed. Same scenario and seed as
# position-fb-lisa-on.yaml: the traces agree (docs/HIL.md says how closely, and why).
extends: position-fb-lisa-on.yaml
name: hil-position-fb-emulated
description: "HIL: position test, FB mapping, LISA on; LISA and forceplate over UDP (emulated), the person on them"
components:
  pilot: null
  human: null
  lisa: {adapter: lisa-udp}
  forceplate: {adapter: forceplate-udp}
# With the person on the devices there is no human.fallen: a person who falls steps off the plate,
# which then carries less than 100 N (F_z on the plate is negative under load). Not in the first
# second, while the first load-cell readings come in.
stop:
  - {when: task.done, outcome: completed}
  - {when: forceplate.fz, above: -100.0, after: 1.0, outcome: fell}
