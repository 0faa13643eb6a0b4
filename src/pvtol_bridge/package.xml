<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pvtol_bridge</name>
  <version>0.1.0</version>
  <description>MAVLink bridge: cmd_accel to RC_CHANNELS_OVERRIDE (ArduPilot) or MANUAL_CONTROL (PX4), telemetry to pose and imu, with watchdogs and failsafes.</description>
  <maintainer email="pvtol-suite@example.com">PVTOL node suite team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pvtol_control</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
