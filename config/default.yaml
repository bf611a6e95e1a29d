# compliant_pivot: default parameters (a ROS 2 parameter file).
# The controller values are the paper's Table I and the authors' settings
# (docs/design.md §5). The estimator is the one that works across grasps
# (docs/design.md §4): Ks adaptation, the torque measurement and the grasp
# height, with noise in physical units (the sensor's, the arm's); the paper's own estimator is
# config/paper.yaml (load it after this file). Tests check this file equals
# the node's built-in defaults, and that every declared parameter appears here.
# "runtime" marks what `ros2 param set` may change while the node runs.
compliant_pivot:
  ros__parameters:
    frames:
      base: base_link                  # poses and the twist are expressed in it
      end_effector: l_gripper_tool_frame   # the twist is the velocity of its origin
      sensor: l_force_torque_link      # F/T sensor frame (wrench header frame_id)
      surface: table_tag               # the surface (AprilTag) frame, followed live
      tf_cache_time: 1.0               # [s] pose history per /tf link and of ~/ee_pose (tf2's cache_time)
      tf_tolerance: 0.05               # [s] wrench stamp beyond the ee pose history: hold nearest; farther waits
    pose_source: topics                # 'topics' (~/ee_pose, ~/surface_pose) or 'tf'
    use_sim_time: false                # time from /clock instead of the system clock
    surface:
      tangent_axis: x                  # tag axis used as t (AprilTag: x)
      normal_axis: z                   # tag axis used as n, out of the surface (AprilTag: z)
      filter_time: 0.2                 # runtime; low-pass of the tag pose [s]; 0 = none
    end_effector:
      angle_axis: '-x'                 # end-effector axis along r = pe - pc (tip to grasp point); -x: the tool's x points at the tip
      grasp_offset: [0.0, 0.0, 0.0]    # grasp point in the end-effector frame [m]
    sensor:
      translation: [-0.18, 0.0, 0.0]   # sensor origin in the end-effector frame [m]
      rotation_rpy: [0.0, 0.0, 0.0]    # sensor orientation in the end-effector frame [rad]
      sign: 1.0                        # +1: reports the wrench on the robot; -1: the opposite
      tool_mass: 0.0                   # runtime; mass below the sensor [kg]; 0: rely on the tare
      tool_com: [0.0, 0.0, 0.0]        # runtime; its centre of mass, sensor frame [m]
      gravity: [0.0, 0.0, -9.81]       # in the base frame [m/s^2]
      tare_time: 10.0                  # runtime; ~/tare measures the bias and the noise over this long at least [s]
      tare_samples: 2000.0             # runtime; ... and on until the bias is the mean of this many independent samples
      tare_time_max: 90.0              # runtime; ... but never longer than this [s]
      bias_drift: [0.0, 0.0]           # runtime; how far the bias wanders in a minute [N, N m], 1 sigma per axis; 0: it does not; a second tare sets it
      tare_at_start: false             # tare once at start-up (the object held clear of the surface)
      # runtime; covariance of one sample of [fx fy fz tx ty tz] in the sensor
      # frame, row-major [N^2, N^2 m, (N m)^2]: measured and set by every tare.
      # This prior is a datasheet's: 0.13 N, 0.007 N m, white at the sensor origin.
      noise_covariance: [0.0169, 0.0, 0.0, 0.0, 0.0, 0.0,
                         0.0, 0.0169, 0.0, 0.0, 0.0, 0.0,
                         0.0, 0.0, 0.0169, 0.0, 0.0, 0.0,
                         0.0, 0.0, 0.0, 4.9e-5, 0.0, 0.0,
                         0.0, 0.0, 0.0, 0.0, 4.9e-5, 0.0,
                         0.0, 0.0, 0.0, 0.0, 0.0, 4.9e-5]
      noise_correlation_time: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # runtime; per channel [s], measured by every tare; 0: white
    estimator:
      nominal_rate: 1000.0             # expected wrench rate [Hz]: the acceleration bound's step before the rate is seen
      theta_0: 0.0                     # runtime; grasp rest offset [rad]
      measurement_form: torque         # runtime; 'torque' (tau_e) or 'ratio' (tau_e/fey, the paper)
      # Noise in physical units (docs/design.md §4, "Noise"): variances of one
      # sample at nominal_rate (scaled to the stream's rate), and spectral
      # densities of the process (per second).
      wrench_noise: sensor             # runtime; 'sensor' (sensor.noise_covariance mapped to the grasp point) or 'parameters' (the two values below)
      measurement_variance: [1.5e-4, 2.0e-4, 0.0169]  # runtime; [tau_e/fey m^2 ('parameters' only), theta_e rad^2 (the tag's 2 mrad at 20 Hz, per 1 kHz sample), fey N^2 ('parameters' only)]
      torque_variance: 4.9e-5          # runtime; tau_e in the 'torque' form [(N m)^2], 'parameters' only
      use_height: true                 # runtime; add ye = dx tan(theta_c) as a measurement (the paper: false)
      height_variance: 5.0e-5          # runtime; its variance [m^2] (the tag's 1 mm at 20 Hz, per 1 kHz sample)
      noise_scale_max: 20.0            # runtime; ceiling of the online noise adaptation (1: off)
      noise_adapt_time: 2.0            # runtime; its time constant [s]
      bias_window_time: 2.0            # runtime; innovation-bias test over this long: beyond its bound P fades [s]; 0 = off
      fade_time: 0.1                   # runtime; ... P growing e-fold in this long, never past initial_covariance [s]
      process_noise_density: [1.0e-7, 1.0e-7, 3.0e-4]  # runtime; [xc m^2/s, theta_c rad^2/s, fcy N^2/s]: the model's errors
      adapt_stiffness: true            # runtime; adapt Ks online (the paper's Table I: false)
      stiffness_noise_density: 3.0e-5  # runtime; Ks when adapting [(N m/rad)^2/s]
      initial_covariance: [1.0e-4, 0.09, 0.01, 0.01]  # runtime; [xc m^2, theta_c rad^2, fcy N^2, Ks (N m/rad)^2]
      ks_initial: 0.17                 # runtime; Table I: initial Ks [N m/rad]
      keep_ks: false                   # runtime; keep the learnt Ks at a new contact (same grasp)
      ks_min: 0.01                     # runtime; bounds of the Ks estimate [N m/rad]
      ks_max: 10.0
      contact_force_min: 0.2           # runtime; |fey| below this: no contact, update skipped [N]
      init_force: 0.5                  # runtime; least mean |fey| of the samples averaged to initialise [N]
      init_time: 0.2                   # runtime; in-contact samples averaged for the initial estimate [s]
      contact_loss_time: 0.1           # runtime; contact lost this long aborts the goal [s]
      dx_min: 0.005                    # runtime; |dx| below this: update skipped [m]
      nis_gate: 0.0                    # runtime; NIS above this rejects the sample; 0 = off
      max_dt: 0.1                      # runtime; a longer gap between samples re-starts prediction [s]
    health:                            # plausibility of the estimate (docs/design.md §4, "Health")
      persist_time: 0.2                # runtime; a problem standing this long is a fault [s]
      skip_time: 0.2                   # runtime; updates skipped this long re-initialise the filter [s]
      force_margin: 1.0                # runtime; |f_c - f_e| above force_margin + force_sigmas sqrt(P_fc) [N]
      force_sigmas: 5.0
      height_tolerance: 0.05           # runtime; |y_e - dx tan(theta_c)| above this [m]
      nis_window_time: 0.5             # runtime; running mean of the NIS [s] (chi-square 99.9 % bound): adapt, warn; 0 = off
      nis_warmup_time: 5.0             # runtime; after an initialisation left out of it and of the adaptation [s]
      max_friction: 0.3                # runtime; |f_ex| above max_friction |f_e| + tangential_margin: friction or a bias; 0 = off
      tangential_margin: 0.1           # runtime; [N]
      free_space_time: 0.1             # runtime; an approach's start: the force averaged over this long [s]; 0 = off
      free_space_force: 0.2            # runtime; ... above this (or 5 sigma of the mean) in free air: an untared bias [N]
      max_force_angle: 0.7             # runtime; a force further than this from the normal: a sensor rotation not told [rad]
      direction_force: 0.3             # runtime; ... judged above this force (low-passed 0.05 s) [N]
      converged_x_c: 0.002             # runtime; "converged": sqrt(P[x_c]) below this [m]
      converged_theta_c: 0.01          # runtime; ... and sqrt(P[theta_c]) below this [rad]
      max_lever: 0.5                   # runtime; first contact: largest grasp-to-contact distance [m]
      max_deflection: 1.2              # runtime; first contact: largest turn of the object in the grasp [rad]
    controller:
      regulation_gains: [1.0, 1.0, 0.7]   # runtime; paper: Gamma for [xc, theta_c, fcy] [1/s]
      pivot_gains: [0.7, 0.7, 0.0]        # runtime; paper: Gamma for pivoting [1/s]
      force_guard: [-3.0, -0.5]           # runtime; [f_lower, f_upper] [N] for pivoting
      max_twist: [0.1, 0.1, 0.05]         # runtime; authors: [m/s, m/s, rad/s], scaled as a whole
      deadband: [0.0, 0.0, 0.0]           # runtime; task errors below these give no command
      dx_min: 0.01                        # runtime; Jt^-1 evaluated at |dx| >= this [m]
      out_of_plane_position_gain: 1.0     # runtime; hold along k [1/s]
      out_of_plane_orientation_gain: 1.0  # runtime; hold about t and n [1/s]
    approach:
      speed: 0.01                      # runtime; along -n [m/s]
      force_threshold: 1.0             # runtime; paper: contact at 1 N
      dwell: 0.1                       # runtime; authors: for 0.1 s
      timeout: 30.0                    # runtime; give up after [s]
    timeouts:
      wrench: 0.05                     # runtime; older input: zero twist, goal aborted [s]
      ee_pose: 0.1
      surface_pose: 0.5
      sim_sync: 0.1                    # runtime; use_sim_time: wall-clock wait for the clock/poses of a wrench's step [s]
    safety:                            # the envelope: bounds on every command and input
      max_linear_speed: 0.1            # runtime; |v| of the published twist [m/s]
      max_angular_speed: 0.2           # runtime; |w| of the published twist [rad/s]
      max_linear_acceleration: 2.0     # runtime; change of v per second [m/s^2]; zero is never delayed
      max_angular_acceleration: 4.0    # runtime; change of w per second [rad/s^2]
      max_force: 30.0                  # runtime; |F| at the sensor above this stops [N]
      max_torque: 5.0                  # runtime; |M| at the sensor above this stops [N m]
      max_distance: 10.0               # runtime; end-effector and tag farther from the base: refused [m]
      max_ee_jump: 0.02                # runtime; end-effector move between samples [m]
      max_ee_rotation_jump: 0.2        # runtime; [rad]
      max_surface_jump: 0.05           # runtime; tag move between samples [m]
      max_surface_rotation_jump: 0.3   # runtime; [rad]
      x_range: [-1.0, 1.0]             # runtime; grasp point and x_d along t from the tag [m]
      height_range: [0.01, 1.0]        # runtime; grasp point above the surface [m]
      max_angle: 1.4                   # runtime; |theta_e| during a goal, |theta_d| [rad]
      max_duration: 600.0              # runtime; longest goal [s]
      max_stamp_lead: 0.5              # runtime; a wrench stamp ahead of the clock by more is refused [s]
    output:
      twist_frame: base                # 'base' or 'end_effector'
      twist_point: end_effector        # 'end_effector' (frame origin) or 'grasp'
      twist_rate: 0.0                  # [Hz]; 0: one twist per wrench sample
      state_rate: 100.0                # ~/state, ~/object_pose, ~/contact_wrench [Hz]; 0: every sample
      feedback_rate: 50.0              # action feedback [Hz]
      markers_rate: 10.0               # ~/markers [Hz]
      diagnostics_rate: 1.0            # /diagnostics [Hz]
