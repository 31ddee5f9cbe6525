<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>myoe_agent</name>
  <version>0.1.0</version>
  <description>The MYOE agent (QMoP-SSM world model, preference-regret actor-critic, baselines) and the learning nodes: actor, replay server, learner, demo recorder, bringup and the demo tools.</description>
  <maintainer email="myoe-ros@users.noreply.github.com">MYOE-ROS developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>myoe_msgs</exec_depend>
  <exec_depend>myoe_robot_interface</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <!-- Python packages from PyPI without rosdep keys (torch, mujoco, ...) are pinned in
       requirements/requirements.lock at the workspace root. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
