# The forceplate calibration (paper sec. II-B, MODEL.md section 6): known wrenches exciting all six
# axes (dead weights of 200, 500, 800 N at the centre and on a 0.15 m ring, and 150 N lateral pulls
# in x and y at the same points), noisy cells. teleop calibrate forceplate fits J^-T to the trace.
# The plate as built is the Forceplate's 'plate' parameter (a file with its true J^-T):
#   teleop run scenarios/forceplate-calibration.yaml --set forceplate.plate=/path/to/plate.json
extends: forceplate-rig.yaml
name: forceplate-calibration
description: "forceplate calibration: known loads on all six axes, noisy load cells"
parameters:
  bench.profile: loads
  bench.loads: full              # or dead-weights: F_z, M_x, M_y only (calibrate then warns)
  bench.weights: "200 500 800"   # N
  bench.lateral: 150.0           # N
  bench.load_radius: 0.15        # m
  bench.hold: 0.2                # s per load
seed: 4
