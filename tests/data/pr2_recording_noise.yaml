# Wrist F/T noise of the authors' real PR2 recording, fitted by
# scripts/fit_pr2_noise.py (regenerate with it; do not edit by hand).
# Residuals about a centred 9-sample moving average, covariance x 9/8
# (the residual of a 9-point average of white noise has variance 8/9 sigma^2).
# Frame: the wrench at the end effector (grasp point) as the controller
# reports it, in its end-effector axes (f_e, tau_e of the feedback;
# header.frame_id is empty; tau_e.y = torque_c, the grasp-axis torque).
# Units: N and N m; covariance in N^2, N^2 m, N^2 m^2.
source: Manipulation_Experiment_1.bag
topic: /realtime_loop/dexterous_manipulation/feedback
fields: [feedback.f_e.x, feedback.f_e.y, feedback.f_e.z, feedback.tau_e.x, feedback.tau_e.y, feedback.tau_e.z]
frame: grasp       # at the grasp point, end-effector axes (mock: noise_covariance_frame grasp)
rate_hz: 48.635
samples: 969          # non-zero wrench samples
residuals: 961        # samples with a complete 9-sample window
moving_average_window: 9
channels: [fx, fy, fz, tx, ty, tz]
# 6x6, row-major, rows/columns in the channel order
covariance:
  - [1.724768e-02, -1.011747e-03, 9.357940e-04, 2.424920e-04, 1.718856e-04, -5.994096e-05]
  - [-1.011747e-03, 4.588522e-03, -2.811201e-03, 2.565049e-05, -1.169629e-04, -1.329705e-04]
  - [9.357940e-04, -2.811201e-03, 7.103065e-03, -4.474245e-05, 4.659594e-04, -2.452016e-04]
  - [2.424920e-04, 2.565049e-05, -4.474245e-05, 4.355055e-05, -3.164895e-06, 2.234129e-06]
  - [1.718856e-04, -1.169629e-04, 4.659594e-04, -3.164895e-06, 5.154288e-05, -2.215230e-06]
  - [-5.994096e-05, -1.329705e-04, -2.452016e-04, 2.234129e-06, -2.215230e-06, 1.055252e-04]
std: [0.13133, 0.06774, 0.08428, 0.00660, 0.00718, 0.01027]   # N, N, N, N m, N m, N m
correlation:
  - [+1.000, -0.114, +0.085, +0.280, +0.182, -0.044]
  - [-0.114, +1.000, -0.492, +0.057, -0.241, -0.191]
  - [+0.085, -0.492, +1.000, -0.080, +0.770, -0.283]
  - [+0.280, +0.057, -0.080, +1.000, -0.067, +0.033]
  - [+0.182, -0.241, +0.770, -0.067, +1.000, -0.030]
  - [-0.044, -0.191, -0.283, +0.033, -0.030, +1.000]
# lag-1 autocorrelation of the residuals; white noise gives -0.139 here
residual_lag1_autocorrelation: [-0.138, -0.173, -0.216, -0.191, -0.092, -0.277]
