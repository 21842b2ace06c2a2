# A quick check of a study's arms: one subject (the paper study's subject 4, LGLT), FB position, LISA off and
# on on paired seeds; the practised arm (practice, then the chosen gain) and the fixed arm (no practice: the gain
# the practised arm chose with LISA off, in both sections). 12 trials.
#   teleop study scenarios/study-arms-smoke.yaml --out results/study-arms-smoke
name: arms-smoke
description: "One subject, FB position, LISA off and on, paired; a practised and a fixed arm."
seed: 2024
scenario: "{test}-{mapping}-lisa-{lisa}.yaml"
lisa: [off, on]
mappings: [fb]
tests: [position]
trials: 2
pairing: sections
arms:
  practised: {}
  fixed: {from: off}
practice:
  trials: 1
  gains:
    fb: [24, 96]
  targets:
    position: random
subjects:
  - id: 4
    style: lglt
    mapping_order: [fb]
    parameters: {human_height: 1.011, human_mass: 80.0}
    pilot: {visual_delay: 0.192, balance_delay: 0.059, motor_lag: 0.086, tilt_forward: 0.259, tilt_back: 0.151,
            lean_noise: 0.0085, cop_noise: 0.0024}
