<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>world_sim</name>
  <version>0.1.0</version>
  <description>World simulator of the CAEPSO swarm: survivors, obstacles, noise and radio as a pure
    Python model, with the `world` node that steps it in lockstep with the robots.</description>
  <maintainer email="maintainers@caepso-ros2.org">caepso-ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- what its modules import (rosdep keys) -->
  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>tf2_msgs</depend>
  <depend>caepso_msgs</depend>
  <depend>caepso_common</depend>
  <exec_depend>python3-numpy</exec_depend>

  <!-- what its tests in test/ need (the shared helpers in the repository's tests/ too) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
