<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>clover_driver</name>
  <version>0.1.0</version>
  <description>Bluetooth-serial link to the CLOVER robot and its ROS driver node.</description>
  <maintainer email="clover-lab@example.org">CLOVER lab</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>clover_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- the virtual robot as a test peer: the link session and version handshake against its firmware -->
  <test_depend>clover_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
