<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>compliant_pivot</name>
  <version>0.1.0</version>
  <description>In-hand pivoting with a compliant grasp against a surface, estimated from a wrist
    force/torque sensor (Almeida and Karayiannidis, IROS 2017): a ROS 2 node in Rust.</description>
  <maintainer email="dev@compliant-pivot.example.com">compliant_pivot developers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- The node speaks DDS through RustDDS (ros2-client); it needs no rcl at
       run time, only the interfaces its peers use. -->
  <exec_depend>compliant_pivot_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
