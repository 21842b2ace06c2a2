# LISA's step test (paper sec. II-A, Fig. 2b): the end-effector fixed to a frame, force steps of
# +-20, +-60, +-100 N through the open-loop force controller, five trials each, logged at 1 kHz.
# teleop identify lisa measures the 100 % rise time, the settling time and the steady-state error.
extends: lisa-rig.yaml
name: lisa-step
description: "LISA step test: 100 % rise time (A = +-20, +-60, +-100 N; 5 trials each)"
record_every: 1      # 1 kHz, as the paper logged this test
parameters:
  bench.profile: step
  bench.amplitudes: "20 -20 60 -60 100 -100"  # N, tension +
  bench.repeats: 5
  bench.hold: 0.5                             # s at the amplitude
  bench.rest: 0.5                             # s at zero after each step
seed: 2
