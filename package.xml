<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>frame_converter</name>
  <version>0.1.0</version>
  <description>
    Republishes ECEF nav_msgs/Odometry and sensor_msgs/Imu in ECI and in a local NED (and
    ENU) frame, with Groves' equations (Principles of GNSS, Inertial, and Multisensor
    Integrated Navigation Systems, 2nd ed., section 2.5), covariances included.
  </description>
  <maintainer email="maintainers@frame-converter.example.com">frame_converter maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-erfa</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-astropy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
