"""`world` started with bad parameters: it exits at once, non-zero, with one line on stderr that
names the parameter, and no Python traceback. Real processes, no ROS graph needed beyond rclpy.init.
"""
import os
import signal
import subprocess
import time

import pytest

import helpers

BAD = [
    # (parameter override, what the line must name)
    ('comm_range:=-1.0', 'comm_range'),
    ('survivors:=0', 'survivors'),
    ('noise:=foo', 'noise'),
    ('robots:=abc', 'robots'),              # type mismatch: string for an integer
    ('robots:=1.5', 'robots'),              # type mismatch: double for an integer
    # a list parameter takes any list (dynamic typing, so that `ros2 param dump` lists it when
    # empty): integers are positions too, but not strings, nor a bare number
    ('robot_start:=[a,b,c,d,e,f,g,h,i,j]', 'robot_start'),
    ('robot_types:=3', 'robot_types'),
    ('robot_start:=[1,2,3]', 'robot_start'),   # not one (x, y) per robot
    ('mode:=bogus', 'mode'),
    ('comm_range:=.nan', 'comm_range'),
    ('step_duration:=.inf', 'step_duration'),
    ('realtime_rate:=.inf', 'realtime_rate'),
    ('lockstep_rate:=-1.0', 'lockstep_rate'),
    ('lockstep_timeout:=0.0', 'lockstep_timeout'),
    ('vmax:=.inf', 'vmax'),                 # passes "> 0"; failed later as int(inf), naming nothing
    ('noise_a:=.inf', 'noise_a'),           # NaN credits: every robot would drop every observation
    ('elimination_max:=100000000000', 'elimination_max'),
]
# for all of them together (they run at once; each takes about a second of CPU, some 20 on 2
# cores): only a world that accepted its bad value runs until then. 25 s was too short for CI on a
# busy machine (one of 20 still starting); the bound costs time only when a check fails
TIMEOUT = 120.0


def _start(args):
    return subprocess.Popen([helpers.exe('world_sim', 'world'), '--ros-args', *args],
                            env=helpers.ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, start_new_session=True, text=True)


@pytest.fixture(scope='module')
def results():
    """Every bad start at once (each takes about a second of CPU): {override: (rc, out, err, s)}."""
    procs = {p: (_start(['-p', p]), time.monotonic()) for p, _ in BAD}
    procs['-p robots'] = (_start(['-p', 'robots']), time.monotonic())   # not even name:=value
    ended = {}
    deadline = time.monotonic() + TIMEOUT
    while len(ended) < len(procs) and time.monotonic() < deadline:   # their output is small: pipes never fill
        for key, (proc, t0) in procs.items():
            if key not in ended and proc.poll() is not None:
                ended[key] = time.monotonic() - t0
        time.sleep(0.02)
    out = {}
    for key, (proc, _) in procs.items():
        if proc.poll() is None:   # it accepted the value and is running: a failure
            os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        if key in ended:
            out[key] = (proc.returncode, stdout, stderr, ended[key])
        else:
            out[key] = (None, stdout, stderr + f'\n(still running after {TIMEOUT} s)', TIMEOUT)
    return out


@pytest.mark.parametrize('override,name', BAD, ids=[p for p, _ in BAD])
def test_bad_parameter_is_one_line_naming_it(results, override, name):
    rc, stdout, stderr, seconds = results[override]
    # rc None: still running after TIMEOUT (it accepted the value); the bound is not a speed figure
    assert rc is not None and rc != 0, f'{override}: exit code {rc} after {seconds:.1f} s\n{stdout}{stderr}'
    assert 'Traceback' not in stdout + stderr, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f'{override}: stderr is not one line:\n{stderr}'
    assert lines[0].startswith('world: ') and name in lines[0], lines[0]
    assert 'world ready' not in stdout + stderr        # it never got as far as running


def test_malformed_ros_args_exit_without_traceback(results):
    rc, stdout, stderr, _ = results['-p robots']
    assert rc is not None and rc != 0, stderr
    assert 'Traceback' not in stdout + stderr, stderr
    # rcl itself logs one [ERROR] line first; ours names the rule that did not parse
    last = stderr.strip().splitlines()[-1]
    assert last.startswith('world: ') and "'-p robots'" in last, stderr
