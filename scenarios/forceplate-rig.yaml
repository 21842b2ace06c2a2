# The forceplate calibration rig (paper sec. II-B): the Bench puts known point loads on the plate's
# top surface (through the Forceplate's subject inputs: the load point and minus the load) and the
# six load cells read them. forceplate-calibration.yaml extends this file.
name: forceplate-rig
step: 0.001
stop_time: 3600.0    # s: an upper bound; the Bench ends the run when its loads are done
record_every: 5      # 200 Hz
master: gauss-seidel

components:
  bench:      {fmu: Bench}
  forceplate: {fmu: Forceplate}

order: [bench, forceplate]

connections:
  - bench.cop_x -> forceplate.cop_x
  - bench.cop_y -> forceplate.cop_y
  - bench.grf_x -> forceplate.grf_x
  - bench.grf_y -> forceplate.grf_y
  - bench.grf_z -> forceplate.grf_z

# Exactly the columns teleop calibrate forceplate reads, in its order: the known wrench, then the
# six cell readings (trace.csv is then a calibration data file as it stands).
record:
  - bench.wrench_fx
  - bench.wrench_fy
  - bench.wrench_fz
  - bench.wrench_mx
  - bench.wrench_my
  - bench.wrench_mz
  - forceplate.cell_1
  - forceplate.cell_2
  - forceplate.cell_3
  - forceplate.cell_4
  - forceplate.cell_5
  - forceplate.cell_6

stop:
  - {when: bench.done, outcome: completed}
