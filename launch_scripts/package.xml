<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>launch_scripts</name>
  <version>0.1.0</version>
  <description>Launcher of the CAEPSO swarm: the `caepso` command line (engines, runs, benchmarks),
    the `monitor` node, launch files, configurations and past-knowledge files.</description>
  <maintainer email="maintainers@caepso-ros2.org">caepso-ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>caepso_msgs</depend>
  <depend>caepso_common</depend>
  <depend>world_sim</depend>
  <depend>caepso_ros</depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2bag</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
