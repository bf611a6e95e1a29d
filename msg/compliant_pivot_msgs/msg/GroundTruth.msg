# The mock PR2's true contact state, for evaluation only (never an input of the node).
# Planar quantities in the surface frame, same conventions as ContactState.
std_msgs/Header header        # stamp of the wrench sample it belongs to; frame_id: surface frame
bool in_contact
float64 x_c                   # true contact point [m]
float64 theta_c               # true object angle [rad]
float64 f_c                   # true normal contact force f_cy [N] (negative when pushing down)
float64 k_s                   # effective (secant) stiffness tau / deflection [N m / rad]
float64 x_e                   # true grasp point [m]
float64 y_e
float64 theta_e               # true end-effector angle [rad]
float64 deflection            # spring deflection theta_c - theta_e + theta_0 [rad]
