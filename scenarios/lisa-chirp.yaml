# LISA's chirp test (paper sec. II-A, Fig. 2c): actuation off, a person back-drives the end-effector
# with a sine sweep for 10 s, logged at 1 kHz. teleop identify lisa fits a second-order transfer
# function from the force on the end-effector to its position: the reflected inertia.
extends: lisa-rig.yaml
name: lisa-chirp
description: "LISA chirp test: reflected inertia (10 s sine sweep of the back-driven end-effector)"
record_every: 1      # 1 kHz, as the paper logged this test
parameters:
  bench.profile: chirp
  bench.chirp_duration: 10.0   # s
  bench.chirp_amplitude: 0.05  # m
  bench.chirp_f0: 0.3          # Hz
  bench.chirp_f1: 5.0          # Hz
seed: 3
