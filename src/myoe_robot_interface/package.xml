<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>myoe_robot_interface</name>
  <version>0.1.0</version>
  <description>The robot side of MYOE-ROS, without torch: the robot contract (spec, env API, message/array conversions), the node helpers (QoS, declared parameters, run_node), the hardware base (fixed-rate node, safety layer, camera) and the pseudo-terminal emulator base the drivers build on.</description>
  <maintainer email="myoe-ros@users.noreply.github.com">MYOE-ROS developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>myoe_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <!-- No torch: a robot computer installs this and a driver, not the learning package. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
