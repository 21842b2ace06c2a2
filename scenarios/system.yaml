# The teleoperation loop of Wang and Ramos: seven FMUs and their standard wiring.
# Scenario files extend this one and set the experiment (see orchestrator/scenario.py).
name: teleop-loop
step: 0.001          # s: the master's macro step, 1 kHz as on the paper's cRIO
stop_time: 33.0      # s: 3 s countdown + 30 s to complete the task
record_every: 5      # macro steps per logged row: 200 Hz, as the paper logged
master: gauss-seidel

components:
  pilot:      {fmu: Pilot}
  human:      {fmu: HumanLIP}
  lisa:       {fmu: Lisa}
  forceplate: {fmu: Forceplate, inputs: {cop_y: 0.0, grf_y: 0.0}}
  robot:      {fmu: RobotLIP}
  mapping:    {fmu: Mapping}
  task:       {fmu: Task}

# Gauss-Seidel order: a connection from a component earlier in this list carries the
# value at the end of the current step; one from a later component, the value at its
# start. The loops are broken where the second kind appears:
#   pilot  <- human, lisa, robot, task   the subject acts on what it saw and felt a step ago
#   human  <- lisa.force                 LISA's force lags the body by one step (1 ms)
#   lisa   <- mapping.force_cmd          the force command is the previous step's
#   robot  <- mapping.cop_cmd            the robot applies the CoP computed from its last state
order: [pilot, human, lisa, forceplate, robot, mapping, task]

connections:
  # What the task display shows the subject (paper Fig. 6a)
  - robot.x -> pilot.robot_x
  - robot.cop -> pilot.robot_cop
  - task.target_x -> pilot.target_x
  - task.countdown_left -> pilot.countdown
  # What the subject feels of its own body
  - human.com -> pilot.com
  - human.com_vel -> pilot.com_vel
  - human.cop -> pilot.cop
  - lisa.force -> pilot.force
  - human.lean -> pilot.lean
  # The subject moves its body; LISA pushes on it
  - pilot.cop_cmd -> human.cop_cmd
  - pilot.lean_cmd -> human.lean_cmd
  - lisa.force -> human.lisa_force
  # The HMI senses the body: LISA the CoM (back at navel height), the forceplate the CoP
  - human.back_x -> lisa.back_x
  - human.cop -> forceplate.cop_x
  - human.grf_x -> forceplate.grf_x
  - human.grf_z -> forceplate.grf_z
  # The mappings: human tilt to robot CoP, and to LISA's spring force
  - lisa.back_x_measured -> mapping.back_x_measured
  - forceplate.cop_x_measured -> mapping.cop_x_measured
  - robot.x -> mapping.robot_x
  - robot.v -> mapping.robot_v
  - mapping.cop_cmd -> robot.cop_cmd
  - mapping.force_cmd -> lisa.force_cmd
  # The experiment watches the robot
  - robot.x -> task.robot_x

# One value feeding several component parameters, so they cannot disagree.
shared_parameters:
  mapping:        {value: 1, to: [mapping.mode, pilot.mapping], description: "1 = FB, 2 = FF"}
  gain:           {value: 24.0, to: [mapping.gain, pilot.gain], description: "K_FB or K_FF"}
  human_height:   {value: 1.0, unit: m, to: [human.height, mapping.human_height, pilot.body_height]}
  human_mass:     {value: 70.0, unit: kg, to: [human.mass, pilot.body_mass]}
  robot_height:   {value: 0.5, unit: m, to: [robot.height, mapping.robot_height, pilot.robot_height]}
  robot_max_tilt: {value: 20.0, unit: deg, to: [robot.max_tilt, mapping.robot_max_tilt, pilot.robot_max_tilt]}
  # The body's lags and lean limit, as the body has them and as the OFC pilot's internal model knows them
  cop_tau:        {value: 0.04, unit: s, to: [human.cop_tau, pilot.cop_tau]}
  lean_tau:       {value: 0.15, unit: s, to: [human.lean_tau, pilot.lean_tau]}
  lean_max:       {value: 0.25, unit: m, to: [human.lean_max, pilot.lean_max]}
  # LISA's spring, scaled (a design sweep's knob), as the Mapping commands it and as the OFC pilot practised with it
  k_hmi_scale:    {value: 1.0, to: [mapping.k_hmi_scale, pilot.k_hmi_scale],
                   description: "scale of K_HMI; force_max still caps the force"}
  # LISA's force cap, as the Mapping's spring clamps it and as the OFC pilot's internal model has it
  # (this value and k_hmi_scale's are fmus/models/limits.py's; tests/test_limits.py holds them to it)
  force_max:      {value: 100.0, unit: N, to: [mapping.force_max, pilot.force_max],
                   description: "LISA's maximum force: the spring reaches it at robot_max_tilt of human tilt"}

record:
  - task.target_x
  - task.hold_time
  - robot.x
  - robot.v
  - robot.cop
  - robot.tilt_deg
  - robot.saturated
  - mapping.cop_cmd
  - mapping.vel_cmd
  - mapping.tilt
  - mapping.tilt_deg
  - mapping.force_cmd
  - lisa.back_x_measured
  - lisa.force_measured
  - lisa.force
  - forceplate.cop_x_measured
  - human.com
  - human.cop
  - human.lean
  - human.back_x
  - pilot.tilt_des
  - pilot.cop_cmd
  - pilot.lean_cmd

stop:
  - {when: task.done, outcome: completed}
  - {when: human.fallen, outcome: fell}
