cmake_minimum_required(VERSION 3.16)
project(colpitts_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/OscillatorState.msg"
  "msg/ControlInput.msg"
  "msg/SyncError.msg"
  "msg/ParameterEstimates.msg"
  "srv/PublishLogChunk.srv"
  DEPENDENCIES std_msgs
)

# The ROS 2 wheels export targets whose include directories name their build host's Python.
include(cmake/fix_wheel_include_dirs.cmake)
fix_wheel_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
