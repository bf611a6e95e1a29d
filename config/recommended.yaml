# compliant_pivot: the estimator we recommend beyond the paper, for a grasp
# whose spring is not linear (most compliant fingertips). Load after
# default.yaml:  --params-file config/default.yaml --params-file config/recommended.yaml
#
# Measured against the paper's form (README, "Results"): with Ks adaptation,
# the torque measurement and the grasp height as a fourth measurement make
# theta_c and x_c observable from geometry, so Ks converges to the effective
# (secant) stiffness instead of absorbing the bias.
/**:
  ros__parameters:
    estimator:
      adapt_stiffness: true
      measurement_form: torque       # y1 = tau_e, h1 = dx fcy: no division by the measured force
      use_height: true               # y4 = ye, h4 = dx tan(theta_c): the surface is known
      height_noise: 10.0             # same scale as the others; 1e-4 diverges (docs/design.md §4)
      stiffness_noise: 3.0e-4        # 10x Table I: Ks settles in about 4 s instead of never
