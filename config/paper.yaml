# compliant_pivot: the paper's estimator (Almeida & Karayiannidis, IROS 2017,
# Table I), for comparison with the paper. Load after default.yaml:
#
#   compliant_pivot --ros-args --params-file config/default.yaml --params-file config/paper.yaml
#
# The defaults differ in three ways (docs/design.md §4): Ks is adapted, the
# first measurement is the torque tau_e rather than tau_e / f_ey, and the
# grasp height y_e = dx tan(theta_c) is a fourth measurement. Without them a
# grasp stiffer or softer than ks_initial leaves theta_c off by 0.1-0.6 rad
# (README, "Results"), which the health checks then report as a fault.
/**:
  ros__parameters:
    estimator:
      measurement_form: ratio        # y1 = tau_e / f_ey, h1 = dx
      use_height: false
      adapt_stiffness: false         # the experiments' "+ Ks adaptation" rows set it true
      stiffness_noise: 3.0e-5        # Table I
