# frame_converter parameters. Keyed /** so the file fits any node name and namespace:
#   ros2 run frame_converter frame_converter --ros-args --params-file frame_converter.yaml
# Doubles must be written with a decimal point (45.0, not 45).
/**:
  ros__parameters:
    # Where the NED/ENU origin comes from: parameters (latitude, longitude, altitude below)
    # or first_fix (the first valid Odometry, and the next one after each call of the
    # ~/reset_origin service; the node then sets latitude, longitude and altitude to it).
    origin: parameters
    # NED/ENU origin: geodetic latitude and longitude (degrees), height (m) above
    # altitude_reference. Run-time changeable; set all three at once with `ros2 param set` per value, or a
    # SetParametersAtomically call to move the origin in one step.
    latitude: 45.0
    longitude: 45.0
    altitude: 0.0
    # What every geographic height read or written is above (altitude, NavSatFix in and
    # out, origin, the fromLL/toLL/datum services): ellipsoid (WGS-84, as NavSatFix defines
    # it) or msl (mean sea level, the EGM96 geoid; MAVLink, NMEA GGA). ECEF, ECI, NED and ENU
    # stay geometric. Switching it at run time keeps the origin and restates its altitude.
    altitude_reference: ellipsoid
    # Stamp time (s) at which ECI and ECEF coincide, and the Earth rate (rad/s).
    t0: 0.0
    earth_rate: 7.292115e-05
    # REP 105 calls ECEF `earth`.
    ecef_frame_id: earth
    eci_frame_id: eci
    ned_frame_id: ned
    enu_frame_id: enu
    # child: Odometry twist in child_frame_id axes (nav_msgs); parent: in ECEF axes.
    twist_frame: child
    # fixed: NED axes at the origin; local_level: NED axes at the body (transport rate).
    ned_mode: fixed
    # Which frames to publish (read-only: set at start).
    outputs: [eci, ned, enu]
    # Largest stamp difference (s) between an Imu and the Odometry it borrows r, v from.
    max_odom_age: 0.5
    # Quaternions whose norm is within 1 +- this are renormalised; others are dropped.
    quaternion_tolerance: 0.001
    # ECI model: groves (the frame that coincided with ECEF at t0, turning at earth_rate)
    # or gcrs (IAU 2006/2000A through ERFA; header stamps are then read as UTC). For gcrs,
    # UT1 - UTC (s) and the pole coordinates (arcsec) from IERS Bulletin A.
    eci_model: groves
    dut1: 0.0
    polar_motion_x: 0.0
    polar_motion_y: 0.0
    # first_fix and ~/reset_origin take only a fix whose horizontal standard deviation
    # (m, from its covariance) is at most this; 0.0 takes any fix.
    origin_max_std: 0.0
    # Publish `fix` (NavSatFix) of every converted Odometry (read-only: set at start).
    # true for map tools (Foxglove's Map panel, mapviz).
    fix_output: false
    # What spins the node (read-only: set at start): events (rclpy's EventsExecutor: a
    # third of the CPU per message of rclpy.spin) or single_threaded (rclpy.spin).
    executor: events
    # Each message taken, converted and published in compiled code on rcl, in a thread of
    # the node's, Python only for the rest (read-only); false: all through the executor.
    data_plane: true
    # Configure and activate at start (read-only); false: start unconfigured, for
    # `ros2 lifecycle set` or Nav2's lifecycle manager (docs/lifecycle.md).
    autostart: true
    # TF (needs tf2_msgs): /tf_static earth -> ned and earth -> enu (the origin, re-sent when
    # it changes), /tf eci -> earth at each converted Odometry stamp (with eci an output).
    publish_tf: false
    # A sensor-framed Imu (REP 145): its orientation relative to the local-level enu or ned
    # axes at the body (or ecef); what its linear_acceleration holds (auto: a_eb^e when
    # ECEF-framed, the specific force f_ib^b when sensor-framed); and whether its outputs
    # keep the sensor's rate and acceleration (raw) or carry the body's relative to each
    # output frame, gravity and the Earth rate removed (kinematic).
    imu_orientation_reference: enu
    imu_acceleration: auto
    imu_outputs: raw
