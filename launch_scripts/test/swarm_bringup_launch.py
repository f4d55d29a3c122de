"""launch_testing test of the bringup: swarm.launch.py, as installed, to a finished mission.

Run it with `launch_test` (test_bringup.py does, as a subprocess): launch_testing's pytest plugin
is written for the pytest 7 of Jazzy's apt packages, and this workspace runs a newer pytest. Its
name is not test_*.py, so pytest itself never collects it.

Two pso robots and a 60-step run: the world and every robot must end on their own, the world
must say the run finished (done), every process must exit 0, and the summary must be written.
"""
import json
import os
import tempfile
import unittest

from ament_index_python.packages import get_package_share_directory
import launch
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
import launch_testing
import launch_testing.actions
import launch_testing.asserts

ROBOTS, STEPS = 2, 60
FOLDER = tempfile.mkdtemp(prefix='caepso_bringup_')
OUTPUT = os.path.join(FOLDER, 'run')


def generate_test_description():
    """The swarm of swarm.launch.py with a small params file, and ReadyToTest."""
    params = os.path.join(FOLDER, 'small.yaml')
    with open(params, 'w') as f:
        f.write(f'/world:\n  ros__parameters:\n    max_steps: {STEPS}\n')
    launch_file = os.path.join(get_package_share_directory('launch_scripts'), 'launch', 'swarm.launch.py')
    swarm = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(launch_file),
        launch_arguments={'robots': str(ROBOTS), 'controller': 'pso', 'params_file': params,
                          'output_dir': OUTPUT}.items())
    return launch.LaunchDescription([swarm, launch_testing.actions.ReadyToTest()])


class TestMission(unittest.TestCase):
    """While the swarm runs."""

    def test_every_robot_and_the_world_end_the_run(self, proc_output):
        """Every robot logs its end, then the world its finished run."""
        for i in range(ROBOTS):
            proc_output.assertWaitFor(f'run ended: robot {i} exits (the world ended the run at step {STEPS})',
                                      timeout=180, stream='stderr')
        proc_output.assertWaitFor(f'run finished (done) at step {STEPS}', timeout=60, stream='stderr')


@launch_testing.post_shutdown_test()
class TestAfterShutdown(unittest.TestCase):
    """Once every process has ended."""

    def test_every_process_exits_0(self, proc_info):
        """The world and the robots exit 0."""
        launch_testing.asserts.assertExitCodes(proc_info)

    def test_the_summary_is_written(self):
        """The world's summary.json holds the whole run."""
        with open(os.path.join(OUTPUT, 'summary.json')) as f:
            summary = json.load(f)
        self.assertEqual(summary['steps_run'], STEPS)
