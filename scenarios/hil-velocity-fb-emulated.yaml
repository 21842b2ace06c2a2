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
