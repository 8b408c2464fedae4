cmake_minimum_required(VERSION 3.8)
project(control_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

file(GLOB _msgs RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} msg/*.msg)
file(GLOB _actions RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} action/*.action)
rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msgs} ${_actions}
  DEPENDENCIES action_msgs builtin_interfaces std_msgs trajectory_msgs
)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
