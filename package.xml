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

  <!-- The Python tests (tests/python, pytest with rclpy peers): what they
       import. cyclonedds, mcap, mcap_ros2 and rosbags have no rosdep keys:
       scripts/requirements-ros.txt installs them from PyPI. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>python3-matplotlib</test_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>rmw_fastrtps_cpp</test_depend>
  <test_depend>action_msgs</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>compliant_pivot_msgs</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>rcl_interfaces</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>std_srvs</test_depend>
  <test_depend>tf2_msgs</test_depend>
  <test_depend>visualization_msgs</test_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
