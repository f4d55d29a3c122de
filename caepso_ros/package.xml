<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>caepso_ros</name>
  <version>0.1.0</version>
  <description>Robot controllers of the CAEPSO swarm (random, linear, PSO, AEPSO, CAEPSO) as a pure
    Python core, and the `robot` node that runs one controller per process.</description>
  <maintainer email="maintainers@caepso-ros2.org">caepso-ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- what its modules import (rosdep keys) -->
  <depend>rclpy</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>caepso_msgs</depend>
  <depend>caepso_common</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- what its tests in test/ need (the shared helpers in the repository's tests/ too) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- the controller tests drive a scripted world (tests/sim_helpers.py): tests only, the
       robot's code never imports world_sim (launch_scripts/test/test_import_graph.py) -->
  <test_depend>world_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
