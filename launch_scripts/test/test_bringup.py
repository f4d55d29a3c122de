"""The bringup as a launch_testing test: swarm.launch.py to a finished mission (swarm_bringup_launch.py).

launch_testing's pytest plugin is written for the pytest 7 of Jazzy's apt packages, not the pytest
of this workspace, so the file runs under `launch_test` in a subprocess; its exit status and its
report are what is checked.
"""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import helpers

LAUNCH_TEST = Path(__file__).resolve().parent / 'swarm_bringup_launch.py'


def test_the_bringup_launch_test_passes():
    helpers.require_ros2_tools()
    tool = Path(sys.executable).parent / 'launch_test'
    tool = str(tool) if tool.exists() else shutil.which('launch_test')
    if tool is None:
        pytest.fail('launch_test is not installed: `make setup` installs it from ../shared/ros2-upstream')
    p = subprocess.run([tool, str(LAUNCH_TEST)], env=helpers.ros_env(), capture_output=True, text=True, timeout=600)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-4000:]
    # the active test and the two post-shutdown ones, each reported OK
    assert out.count('\nOK') >= 2 and 'Ran 1 test' in out and 'Ran 2 tests' in out, out[-4000:]
    assert 'Traceback' not in out and '[FATAL]' not in out, out[-4000:]
