<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>
    The TFMessage message of ROS 2 Jazzy's tf2_msgs, and nothing else, built into the venv
    by `make venv` because PyPI carries no wheel of tf2_msgs (issue 21). A ROS install has
    its own tf2_msgs; this one is for the pip route only.
  </description>
  <maintainer email="maintainers@frame-converter.example.com">frame_converter maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
