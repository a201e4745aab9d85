<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>clover_model</name>
  <version>0.1.0</version>
  <description>The CLOVER paper's dynamical model: parameters, band, equilibria, jump, fit, sweep, optimum and their plots (numpy/scipy, no ROS).</description>
  <maintainer email="clover-lab@example.org">CLOVER lab</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>clover_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
