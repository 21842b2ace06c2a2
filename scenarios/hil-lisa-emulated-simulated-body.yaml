# Swap one FMU and nothing else: LISA behind its UDP adapter (served by 'teleop emulate lisa'), the rest
# of position-fb-lisa-on.yaml unchanged. The simulated body (HumanLIP, Pilot) stays in the system, so
# the adapter sends the body's position with each command (flag BODY_FROM_HOST) and the emulator's LISA
# is strapped to that simulated body instead of its own person. Only an emulator can do this; a real
# LISA needs a person on it (see hil-position-fb-emulated.yaml).
extends: position-fb-lisa-on.yaml
name: hil-lisa-emulated-simulated-body
description: "HIL, one device: LISA over UDP (emulated) on the simulated body; position test, FB mapping, LISA on"
components:
  lisa: {adapter: lisa-udp}
