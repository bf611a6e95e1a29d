# compliant_pivot on a PR2, left arm: the defaults of config/default.yaml with
# the PR2's frames. Load after default.yaml or alone (unset keys keep the
# built-in defaults, which are default.yaml's).
/**:
  ros__parameters:
    frames:
      base: torso_lift_link            # the PR2 Cartesian controllers' root; base_link works too
      end_effector: l_gripper_tool_frame   # between the fingertips: the grasp point, no offset
      sensor: l_force_torque_link
      surface: table_tag
    pose_source: tf                    # apriltag_ros on ROS 2 publishes TF only
    end_effector:
      grasp_offset: [0.0, 0.0, 0.0]
    sensor:
      # l_force_torque_link sits at the wrist, about 0.18 m behind the tool frame.
      translation: [-0.18, 0.0, 0.0]
      rotation_rpy: [0.0, 0.0, 0.0]
    output:
      twist_frame: base
      twist_point: end_effector
