<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>caepso_common</name>
  <version>0.1.0</version>
  <description>What the CAEPSO world, robots and tools share: the step protocol's dataclasses, every
    caepso_msgs conversion, the checks of received messages, the QoS profiles, the map grid, the
    seeded generators and the node start-up helpers. Depends on neither world_sim nor caepso_ros.</description>
  <maintainer email="maintainers@caepso-ros2.org">caepso-ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- what its modules import (rosdep keys) -->
  <depend>rclpy</depend>
  <depend>rcl_interfaces</depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>caepso_msgs</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- what its tests in test/ need (the shared helpers in the repository's tests/ too) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
