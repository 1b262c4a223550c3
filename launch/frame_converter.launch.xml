<?xml version="1.0"?>
<!--
  The frame_converter node with the shipped parameter file, for example:
    ros2 launch frame_converter frame_converter.launch.xml namespace:=/vehicle \
      odom_topic:=/gnss/odom_ecef imu_topic:=/gnss/imu_ecef
  Topic arguments are remaps: a relative name is resolved in the node's namespace.
-->
<launch>
  <arg name="namespace" default=""
       description="Namespace of the node and of its relative topics (empty: none)"/>
  <arg name="params_file"
       default="$(find-pkg-share frame_converter)/config/frame_converter.yaml"
       description="Parameter file (keyed /** so it fits any node name)"/>
  <arg name="odom_topic" default="ecef/odom"
       description="ECEF nav_msgs/Odometry input, the remap of ecef/odom"/>
  <arg name="imu_topic" default="ecef/imu"
       description="ECEF sensor_msgs/Imu input, the remap of ecef/imu"/>
  <arg name="gnss_topic" default="gnss/fix"
       description="GNSS sensor_msgs/NavSatFix input, the remap of gnss/fix"/>
  <arg name="autostart" default="true"
       description="Configure and activate at start (false: unconfigured, for a lifecycle manager)">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="log_level" default="info" description="Logging level of the node">
    <choice value="debug"/>
    <choice value="info"/>
    <choice value="warn"/>
    <choice value="error"/>
    <choice value="fatal"/>
  </arg>

  <node pkg="frame_converter" exec="frame_converter" name="frame_converter"
        namespace="$(var namespace)" output="screen"
        ros_args="--log-level $(var log_level)">
    <param from="$(var params_file)"/>
    <param name="autostart" value="$(var autostart)"/>
    <remap from="ecef/odom" to="$(var odom_topic)"/>
    <remap from="ecef/imu" to="$(var imu_topic)"/>
    <remap from="gnss/fix" to="$(var gnss_topic)"/>
  </node>
</launch>
