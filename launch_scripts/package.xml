<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>launch_scripts</name>
  <version>0.1.0</version>
  <description>Launcher of the CAEPSO swarm: the `caepso` command line (engines, runs, benchmarks),
    the `monitor` node, launch files, configurations and past-knowledge files.</description>
  <maintainer email="maintainers@caepso-ros2.org">caepso-ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- what its modules import (rosdep keys) -->
  <depend>rclpy</depend>
  <depend>builtin_interfaces</depend>
  <depend>rosgraph_msgs</depend>
  <depend>caepso_msgs</depend>
  <depend>caepso_common</depend>
  <depend>world_sim</depend>
  <depend>caepso_ros</depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Imported too, with no rosdep key that we know of, so installed from requirements.txt (pip):
       rosbags (caepso record/report/play read and write bags without rosbag2), dask.distributed
       (caepso paper/sweep on a cluster), and, only to read a foreign bag compressed that way, lz4
       and backports.zstd. ros2bag is not used: `caepso record` does what `ros2 bag record` does. -->

  <!-- what its tests in test/ need (the shared helpers in the repository's tests/ too) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>composition_interfaces</test_depend>
  <!-- the upstream tools the integration tests drive the swarm with, and its launch test -->
  <test_depend>ros2cli</test_depend>
  <test_depend>ros2launch</test_depend>
  <test_depend>ros2run</test_depend>
  <test_depend>ros2topic</test_depend>
  <test_depend>ros2param</test_depend>
  <test_depend>ros2node</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>launch_testing_ros</test_depend>
  <!-- the linters of test_lint.py (ament_lint_auto's) -->
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <!-- tests only, pip (requirements.txt), no rosdep key that we know of: mcap, mcap-ros2-support -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
