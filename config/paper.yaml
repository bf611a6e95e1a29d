# compliant_pivot: the paper's estimator (Almeida & Karayiannidis, IROS 2017,
# Table I), for comparison with the paper. Load after default.yaml:
#
#   compliant_pivot --ros-args --params-file config/default.yaml --params-file config/paper.yaml
#
# The defaults differ in four ways (docs/design.md §4): Ks is adapted, the
# first measurement is the torque tau_e rather than tau_e / f_ey, the grasp
# height y_e = dx tan(theta_c) is a fourth measurement, and the noise is the
# sensor's and the tag's rather than Table I's. Without them a
# grasp stiffer or softer than ks_initial leaves theta_c off by 0.1-0.6 rad
# (README, "Results"), which the health checks then report as a fault.
#
# Table I gives its noise per 1 ms step and per sample in no unit; here it is
# put in the parameters' physical units with one factor c = 0.0169 / 5000
# (the variance of f_ey becomes the sensor's (0.13 N)^2; a value per step is
# a density times 1000 Hz): every ratio is Table I's, so the estimate is the
# paper's (docs/design.md §4, "Noise"). Its covariance is then not honest
# (NEES far above its band, README "Results"), so the NIS check is off: it
# would end every goal.
/**:
  ros__parameters:
    estimator:
      measurement_form: ratio        # y1 = tau_e / f_ey, h1 = dx
      wrench_noise: parameters       # Table I's values below, not the measured sensor noise
      use_height: false
      adapt_stiffness: false         # the experiments' "+ Ks adaptation" rows set it true
      measurement_variance: [6.76e-4, 3.38e-5, 0.0169]     # Table I: 200, 10, 5000 (times c)
      process_noise_density: [3.38e-5, 3.38e-5, 3.38e-6]  # Table I: 1e-2, 1e-2, 1e-3 per step (times 1000 c)
      stiffness_noise_density: 1.014e-7                    # Table I: 3e-5 per step (times 1000 c)
      initial_covariance: [3.38e-7, 3.38e-7, 3.38e-7, 3.38e-11]  # the authors': 0.1, 0.1, 0.1, 1e-5 (times c)
      noise_scale_max: 1.0           # no adaptation: the paper's fixed noise
      bias_window_time: 0.0          # no fading memory: the paper's plain EKF
    health:
      nis_window_time: 0.0
