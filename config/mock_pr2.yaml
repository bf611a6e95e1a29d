# Mock PR2 (scripts/mock_pr2_node.py): physics and node parameters.
#
# The sections below are the "paper" profile (the default): the paper's
# setup (Almeida & Karayiannidis, IROS 2017) with the effects the estimator
# does not model switched on at moderate levels, and no friction (the paper
# neglects it).  Other profiles (under `profiles:`) override single keys.
# Choose one with `--profile NAME` (or `profile:` here); override any key
# with `--set section.key=value` (value parsed as YAML), e.g.
#     scripts/mock_pr2_node.py --profile hard --set physics.friction_mu=0.2
# Units: SI (m, rad, N, N m, s, Hz).  Conventions: docs/design.md §2 and
# the docstring of scripts/mock_pr2/physics.py.

profile: paper

physics:
  # Surface = AprilTag on the table, pose in base_link (true pose; the node
  # publishes it with jitter).  t = tag x, n = tag z (so k = t x n = -tag y).
  surface_position: [0.6, 0.0, 0.75]
  surface_rpy: [0.0, 0.0, 0.0]          # roll, pitch, yaw (R = Rz Ry Rx)
  surface_tangent_axis: [1.0, 0.0, 0.0] # t in the tag frame
  surface_normal_axis: [0.0, 0.0, 1.0]  # n in the tag frame

  # Object and grasp.
  bar_length: 0.12          # L: grasp axis to tip (unknown to the estimator)
  grasp_offset: [0.0, 0.0, 0.0]   # grasp point in the ee frame (0: l_gripper_tool_frame)
  # The ee (tool) frame as on a real gripper: x from the wrist through the
  # fingertips towards the bar's tip; the axis along r = pe - tip is -x
  # (the node's end_effector.angle_axis '-x'), the sensor is on the wrist side.
  ee_angle_axis: [-1.0, 0.0, 0.0]
  spring_k0: 0.17           # N m/rad at zero deflection (the paper's initial Ks)
  spring_c3: 3.0            # tau = K0 d (1 + c3 d^2): stiffens ~30% at 0.3 rad; 0 = linear
  theta_0: 0.02             # grasp rest offset (d = theta_c - theta_e + theta_0)
  contact_branch: positive  # tip behind the grasp point (dx > 0, the paper's case)
  friction_mu: 0.0          # Coulomb friction at the tip (none: the paper's assumption)
  friction_v_smooth: 0.002  # m/s, f_t = -mu N tanh(v / v_smooth)

  # Arm.
  lag_tau: 0.03             # s, first-order velocity tracking of the commanded twist
  arm_stiffness: 3000.0     # N/m, ee deflection F/K under the contact force; 0 = rigid

  # Wrist force/torque sensor (frame l_force_torque_link).
  sensor_translation: [-0.18, 0.0, 0.0]  # in the ee frame: behind the tool frame, wrist side
  sensor_rpy: [0.0, 0.0, 0.0]
  sensor_sign: 1.0          # +1: reports the wrench the environment applies to the robot
  sensor_bias_force: [0.0, 0.0, 0.0]     # sensor frame, constant
  sensor_bias_torque: [0.0, 0.0, 0.0]
  tool_mass: 0.0            # kg of a load on the ee (gravity in the reading); 0 = off
  tool_com: [0.0, 0.0, 0.0] # its centre of mass, ee frame
  gravity: [0.0, 0.0, -9.81]
  # Noise per sample per axis (white), from the real PR2 recording: per-sample
  # sigma 0.126 N on f_c and 0.0072 N m on the grasp torque at ~50 Hz (std of
  # sample-to-sample differences 0.18 N / 0.010 N m = sqrt(2) sigma); see
  # scripts/mock_pr2/physics.py.
  noise_force: 0.13
  noise_torque: 0.007
  noise_reference: sensor   # white at the sensor origin (a datasheet's); "grasp" or "covariance", or noise_profile (scripts/mock_pr2/params.py)

  # Start: grasp point (x_e, y_e) in the surface frame and theta_e; the bar
  # hangs at rest at theta_e - theta_0 = 0.73 rad, tip 2 cm above the surface
  # (y_e = 0.02 + L sin 0.73).  Approaching along -n to |f_c| = 1 N ends near
  # theta_c = 0.30, the paper's targets.
  initial_planar: [0.25, 0.1, 0.75]
  initial_ee_position: null  # [x, y, z] in base_link: overrides initial_planar
  initial_ee_quaternion: null  # [x, y, z, w] with it (default identity)
  seed: null                # noise RNG seed; null = random

node:
  loop_rate: 1000.0         # Hz: physics step + wrench sample
  pose_rate: 1000.0         # Hz: ee pose and its /tf (a divisor of loop_rate)
  tag_rate: 20.0            # Hz: tag pose and its /tf
  tag_jitter_position: 0.001  # m, std per axis of the published tag position
  tag_jitter_angle: 0.002   # rad, std per axis of the published tag orientation
  ee_pose_noise: 0.0        # m, std per axis (encoder-accurate: 0)
  ground_truth_every: 1     # publish ground truth with every N-th wrench sample
  cmd_timeout: 0.1          # s: a command older than this (by arrival) counts as zero
  consumer_delay: 0.0       # s from a twist's arrival to the arm acting on it (the consumer's latency)
  consumer_rate: 0.0        # Hz at which the arm takes a new twist, holding it between; 0 = every step
  publish_tf: true          # /tf with the poses, /tf_static ee -> sensor
  max_dt: 0.02              # s: physics step clamp when the loop stalls
  status_period: 0.0        # s between status lines on stderr (0: off)
  base_frame: base_link
  ee_frame: l_gripper_tool_frame
  sensor_frame: l_force_torque_link
  tag_frame: table_tag
  wrench_topic: /pr2/l_wrist_ft
  ee_pose_topic: /pr2/l_gripper_tool_pose
  tag_pose_topic: /pr2/table_tag_pose
  ground_truth_topic: /pr2/ground_truth
  twist_topic: /pr2/l_arm_twist
  # Faults for tests (all off).
  drop_wrench: 0.0          # probability per sample
  drop_ee_pose: 0.0
  drop_tag_pose: 0.0
  delay_wrench: 0.0         # s: published this long after its stamp
  delay_ee_pose: 0.0
  delay_tag_pose: 0.0
  stop_wrench_after: null   # s: stop publishing the wrench after this long
  nan_probability: 0.0      # probability per wrench sample of a NaN component
  # Lock-step mode (simulated time; also --lockstep, --step-timeout, --gate):
  # /clock from sim_start, one 1/loop_rate step at a time, each waiting for
  # the twist stamped with its wrench stamp.  Off: real time (demo, benchmark).
  lockstep: false
  lockstep_timeout: 1.0     # s of wall time a step waits for its twist (then counted, logged, advanced)
  sim_start: 100.0          # s: sim time of the start (step k at sim_start + k / loop_rate)
  clock_topic: /clock
  lockstep_handshake: true  # before step 1, wait for a first twist (the node's idle zero twist once it has /clock)
  gate: false               # step only up to the sim time last received on gate_topic
  gate_topic: /pr2/sim/run_until   # rosgraph_msgs/Clock, reliable transient local (the runner's)
  paused_topic: /pr2/sim/paused    # rosgraph_msgs/Clock: the last step done when the gate holds

profiles:
  paper: {}

  # Everything the estimator does not model, harder: friction, a stiffer
  # non-linearity, larger rest offset, slower arm, softer arm, sensor bias,
  # a tilted table and noisier tag.
  hard:
    physics:
      friction_mu: 0.1
      spring_c3: 5.0
      theta_0: 0.05
      lag_tau: 0.05
      arm_stiffness: 2000.0
      surface_rpy: [0.05, 0.17, 0.1]
      sensor_bias_force: [0.3, -0.2, 0.5]
      sensor_bias_torque: [0.01, -0.005, 0.02]
    node:
      tag_jitter_position: 0.002
      tag_jitter_angle: 0.005

  # The estimator's own assumptions: linear spring, no offset, no lag, rigid
  # arm, no friction, no noise.  For debugging, not for evaluation.
  ideal:
    physics:
      spring_c3: 0.0
      theta_0: 0.0
      lag_tau: 0.0
      arm_stiffness: 0.0
      noise_force: 0.0
      noise_torque: 0.0
      initial_planar: [0.25, 0.1018, 0.75]   # tip 2 cm above with theta_0 = 0
    node:
      tag_jitter_position: 0.0
      tag_jitter_angle: 0.0
