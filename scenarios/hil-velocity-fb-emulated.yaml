# Hardware in the loop, no hardware needed: the velocity test with FB mapping and LISA on, against
# 'teleop emulate lisa' and 'teleop emulate forceplate' with their default options (see
# hil-position-fb-emulated.yaml). The person on the devices replaces Pilot and HumanLIP.
extends: velocity-fb-lisa-on.yaml
name: hil-velocity-fb-emulated
description: "HIL: velocity test, FB mapping, LISA on; LISA and forceplate over UDP (emulated), the person on them"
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
