# compliant_pivot on a PR2: the defaults of config/default.yaml with the
# PR2's frames and gripper geometry, for either arm. Load after default.yaml
# or alone (unset keys keep the built-in defaults, which are default.yaml's);
# start one node per arm in its namespace, as rcl matches sections by the
# node's fully qualified name:
#
#   compliant_pivot --ros-args -r __ns:=/left_arm  --params-file config/pr2.yaml
#   compliant_pivot --ros-args -r __ns:=/right_arm --params-file config/pr2.yaml
#
# The PR2 gripper's tool frame (l/r_gripper_tool_frame, between the
# fingertips) has its x axis from the wrist through the fingertips, towards
# the held bar's tip; r = pe - pc points from the tip back to the grasp
# point, so theta_e is the angle of the tool's -x (docs/design.md §2).
/**:
  ros__parameters:
    frames:
      base: torso_lift_link            # the PR2 Cartesian controllers' root; base_link works too
      surface: table_tag
    pose_source: tf                    # apriltag_ros on ROS 2 publishes TF only
    end_effector:
      angle_axis: '-x'                 # the tool's x points at the bar's tip
      grasp_offset: [0.0, 0.0, 0.0]    # the tool frame is the grasp point
    sensor:
      # The force/torque link sits at the wrist, about 0.18 m behind the tool
      # frame (on the wrist side, -x), its axes along the tool's.
      translation: [-0.18, 0.0, 0.0]
      rotation_rpy: [0.0, 0.0, 0.0]
    output:
      twist_frame: base
      twist_point: end_effector
/left_arm/compliant_pivot:
  ros__parameters:
    frames:
      end_effector: l_gripper_tool_frame
      sensor: l_force_torque_link
/right_arm/compliant_pivot:
  ros__parameters:
    frames:
      end_effector: r_gripper_tool_frame
      sensor: r_force_torque_link
