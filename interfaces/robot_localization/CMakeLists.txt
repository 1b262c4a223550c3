cmake_minimum_required(VERSION 3.16)
project(robot_localization)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(geographic_msgs REQUIRED)
# Services: rosidl adds service_msgs, found here so that its targets are fixed up below.
find_package(service_msgs REQUIRED)

# The PyPI wheels' imported targets, made usable here (see the file).
include(${CMAKE_CURRENT_SOURCE_DIR}/../drop_missing_include_directories.cmake)
drop_missing_include_directories()

rosidl_generate_interfaces(${PROJECT_NAME}
  srv/FromLL.srv
  srv/FromLLArray.srv
  srv/SetDatum.srv
  srv/ToLL.srv
  DEPENDENCIES geometry_msgs geographic_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
