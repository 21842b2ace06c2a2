# LISA's trapezoid test (paper sec. II-A, Fig. 2a): the end-effector fixed to a frame, trapezoidal
# force commands with time intervals T of 1, 2, 3 s and amplitudes +-20, +-60, +-100 N, five trials
# of each combination, logged at 200 Hz. teleop identify lisa fits the force-current line.
extends: lisa-rig.yaml
name: lisa-trapezoid
description: "LISA trapezoid test: force-current line (T = 1, 2, 3 s; A = +-20, +-60, +-100 N; 5 trials each)"
record_every: 5      # 200 Hz, as the paper logged this test
parameters:
  bench.profile: trapezoid
  bench.intervals: "1 2 3"                    # s
  bench.amplitudes: "20 -20 60 -60 100 -100"  # N, tension +
  bench.repeats: 5
  bench.rest: 1.0                             # s at zero after each trapezoid
seed: 1
