# The lab without a real-time target: LISA's motor through its ODrive on CAN (python-can, SocketCAN
# 'can0', ODrive node 0) and the six load cells on an NI DAQ (nidaqmx, Dev1/ai0:5), with a person on
# the HMI. Needs the hardware and the extras: pip install 'teleop-cosim[hardware]'.
# Set 'gains' to your load-cell amplifiers' N/V; nobody may stand on the plate while the run opens
# (the offsets are tared then). See docs/HIL.md.
extends: position-fb-lisa-on.yaml
name: hil-position-fb-odrive-daq
description: "HIL: position test, FB mapping, LISA on; LISA via ODrive over CAN, forceplate via NI-DAQmx"
components:
  pilot: null
  human: null
  lisa: {adapter: lisa-odrive, options: {interface: socketcan, channel: can0, node_id: 0}}
  forceplate:
    adapter: forceplate-daq
    options: {device: Dev1, channels: "ai0:5", rate: 7580.0, gains: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]}
# With the person on the devices there is no human.fallen: a person who falls steps off the plate,
# which then carries less than 100 N (F_z on the plate is negative under load). Not in the first
# second, while the first load-cell readings come in.
stop:
  - {when: task.done, outcome: completed}
  - {when: forceplate.fz, above: -100.0, after: 1.0, outcome: fell}
