cmake_minimum_required(VERSION 3.16)
project(geographic_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

# The PyPI wheels' imported targets, made usable here (see the file).
include(${CMAKE_CURRENT_SOURCE_DIR}/../drop_missing_include_directories.cmake)
drop_missing_include_directories()

rosidl_generate_interfaces(${PROJECT_NAME}
  msg/GeoPoint.msg
  msg/GeoPose.msg
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
