cmake_minimum_required(VERSION 3.21)
project(compliant_pivot_msgs C CXX)

# Built against the ROS 2 (Kilted) wheels from PyPI by scripts/setup_venv.sh,
# which configures with AMENT_PREFIX_PATH=<venv>, CMAKE_PREFIX_PATH=<venv>,
# Python3_EXECUTABLE=<venv>/bin/python and installs into the venv prefix, so
# rclpy imports the result with no environment variables (docs/design.md section 9).

if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ContactState.msg"
  "msg/GroundTruth.msg"
  "msg/CalibratedValue.msg"
  "action/Manipulate.action"
  "action/Calibrate.action"
  DEPENDENCIES std_msgs action_msgs
)

# The wheels' <pkg>::<pkg>__rosidl_generator_py CMake exports carry the Python
# and NumPy include directories of the machine that built the wheels
# (/opt/python/cp311-cp311/...), which do not exist here: point them at this
# interpreter's.  Usage requirements are read at generate time, so fixing
# every imported target here, after all find_package calls (including those
# made inside rosidl_generate_interfaces), covers them all.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_t IN LISTS _imported)
  if(_t MATCHES "__rosidl_generator_py$")
    set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
      "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
