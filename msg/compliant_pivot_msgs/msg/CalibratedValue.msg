# One value a ~/calibrate goal measured (docs/design.md section 11), with its
# standard deviation, component by component, and the frame it is expressed in.
string name                   # the parameter it sets (sensor.tool_mass, estimator.theta_0, ...) or what it is (bias, ks_tangent, lever_delta)
float64[] value               # one value, or a vector's components (sensor.tool_com: x, y, z; bias: fx fy fz tx ty tz)
float64[] std                 # standard deviation of each component, same length (empty when not known)
string frame                  # the frame: the sensor's (frames.sensor), the end effector's (frames.end_effector),
                              # "grasp" (about k in the surface plane, design section 3), or "" (no frame: a mass)
