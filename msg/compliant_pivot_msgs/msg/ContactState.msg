# Everything the estimator and controller of compliant_pivot know, one sample.
# Planar quantities are in the surface frame (docs/design.md section 2), SI units.
std_msgs/Header header        # stamp of the wrench sample; frame_id: surface frame

uint8 MODE_IDLE=0
uint8 MODE_APPROACH=1
uint8 MODE_REGULATE=2
uint8 MODE_PIVOT=3
uint8 MODE_HOLD=4
uint8 MODE_FAULT=5
uint8 MODE_CALIBRATE=6           # a ~/calibrate goal runs
uint8 mode

# EKF estimates
float64 x_c                   # contact point along the surface tangent [m]
float64 theta_c               # object angle to the surface [rad]
float64 f_c                   # normal contact force f_cy [N] (negative when pushing down)
float64 k_s                   # grasp stiffness [N m / rad]
float64[16] covariance        # row-major over [x_c, theta_c, f_c, k_s]

# Measurements, planar
float64 x_e                   # grasp point along t [m]
float64 y_e                   # grasp point along n [m]
float64 theta_e               # end-effector angle about k [rad]
float64 f_e                   # f_ey = -F_env . n [N]
float64 tau_e                 # tau_e = M_env . k at the grasp point [N m]
float64[3] innovation         # y - h(x_prior) of the last update
float64 nis                   # normalised innovation squared of the last update

# Targets of the active goal, and the task error [x_d - x_c, theta_d - theta_c, f_d - f_c]
float64 x_d
float64 theta_d
float64 f_d
float64[3] error

float64[3] command            # planar twist [xe_dot, ye_dot, theta_e_dot] sent
bool in_contact
bool saturated
bool force_guard              # pivoting: full controller engaged to keep the force in bounds
bool adapting                 # Ks adaptation on
bool initialised              # the EKF has been initialised from an in-contact measurement

# Health of the estimate (docs/design.md section 4, "Health"): the problems
# standing at this sample, one bit each; 0 when none. One that stands for
# health.persist_time during a goal is a fault (see `fault`).
uint8 HEALTH_NIS=1            # windowed NIS above its chi-square bound
uint8 HEALTH_THETA_PINNED=2   # theta_c at its clamp
uint8 HEALTH_KS_PINNED=4      # k_s at estimator.ks_min or ks_max
uint8 HEALTH_FORCE=8          # |f_c - f_e| beyond health.force_margin + force_sigmas sigma
uint8 HEALTH_HEIGHT=16        # y_e below the surface or off dx tan(theta_c)
uint8 HEALTH_SKIPPING=32      # updates skipped in a row (health.max_skips re-initialises)
uint8 HEALTH_TANGENTIAL=64    # |f_ex| beyond health.max_friction |f_e| + tangential_margin (friction, an untared bias)
uint8 health
string update                 # "applied", or why the last EKF update was skipped
string fault                  # empty when healthy
