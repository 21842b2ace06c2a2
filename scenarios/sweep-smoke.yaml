# A quick check of the sweep machinery (docs/study.md, "Sweeps"): one LGLT subject of the paper study
# (S4), OFC pilot, FB position test, both sections, two candidate gains with one practice trial each,
# two measured trials, at two scales of LISA's spring: 2 points x 2 combinations x 4 trials = 16 trials.
#   teleop study scenarios/sweep-smoke.yaml --out results/sweep-smoke
name: sweep-smoke
description: "One subject, FB position, LISA off and on, at K_HMI scales 0 and 2."
sweep: {parameter: mapping.k_hmi_scale, values: [0, 2]}
seed: 2024
scenario: "ofc/{test}-{mapping}-lisa-{lisa}.yaml"
lisa: [off, on]
mappings: [fb]
tests: [position]
trials: 2
practice:
  trials: 1
  gains:
    fb: [24, 48]
subjects:
  - id: 4
    style: lglt
    mapping_order: [ff, fb]
    parameters: {human_height: 1.011, human_mass: 80.0}
    pilot: {visual_delay: 0.192, balance_delay: 0.059, motor_lag: 0.086, tilt_forward: 0.259, tilt_back: 0.151,
            lean_noise: 0.0085, cop_noise: 0.0024}
