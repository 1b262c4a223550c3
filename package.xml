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

  <!-- Every key resolves in rosdistro's rosdep database or, for python3-erfa,
       python3-mcap-pip, python3-dask-pip, python3-distributed-pip and build-essential, in rosdep/frame_converter.yaml (see the README for the source line).
       test/test_dependencies.py checks that every imported module is declared here. -->
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <!-- The compiled core: Cython, the Python headers and a C compiler. -->
  <build_depend>cython3</build_depend>
  <build_depend>python3-dev</build_depend>
  <build_depend>build-essential</build_depend>
  <depend>python3-numpy</depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- publish_tf's /tf and /tf_static. Every ROS install has it; the pip route's venv builds
       it from interfaces/tf2_msgs (PyPI has no wheel of it). -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- The fromLL, fromLLArray, toLL and datum services' types (robot_localization/srv,
       geographic_msgs); the node runs without the services where they are missing, and the
       venv route builds them from interfaces/. -->
  <exec_depend>geographic_msgs</exec_depend>
  <exec_depend>robot_localization</exec_depend>
  <exec_depend>python3-erfa</exec_depend>
  <!-- The demo (frame_converter.demo): its plot and the parameter file. -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- convert_bag (frame_converter.bag): recorded bags and the progress bar. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- convert_bag over many bags in parallel (frame_converter.fleet): Dask distributed. -->
  <exec_depend>python3-dask-pip</exec_depend>
  <exec_depend>python3-apsw-pip</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>
  <!-- launch/frame_converter.launch.xml -->
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-astropy</test_depend>
  <test_depend>python3-pymap3d</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <!-- An independent MCAP reader and writer, for the tests of convert_bag's MCAP. -->
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-psutil</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
