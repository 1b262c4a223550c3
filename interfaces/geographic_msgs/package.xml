<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>geographic_msgs</name>
  <version>1.0.5</version>
  <description>
    GeoPoint and GeoPose of geographic_msgs (ros-geographic-info/geographic_info), and
    nothing else, built into the venv by `make venv` for the node's fromLL/toLL/datum
    services: PyPI carries no wheel of it. A ROS install has its own (ros-jazzy-geographic-msgs).
    Source, commit and license: SOURCE.md.
  </description>
  <maintainer email="maintainers@frame-converter.example.com">frame_converter maintainers</maintainer>
  <license>BSD</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
