"""The `monitor` node, live on a real distributed run, and the pure summariser it shares.

The run is test_bags.py's (one session fixture: a monitor and `caepso record` watch it while a
hostile process publishes fake FINISHED statuses). The monitor subscribes only the swarm's public
topics; its final summary (-p output:=FILE) must equal the world's own summary.json on every key
those topics carry, whatever the fakes said. The monitor on that run's bag played back with
`caepso play` is tests/test_play.py.
"""
import json
import time

import pytest

from helpers import spawn, stop, wait_for_output

from launch_scripts import summary_from_messages as from_messages
from launch_scripts.summary_from_messages import SUMMARY_KEYS, UNKNOWN_KEYS, RunSummary

from test_bags import monitor_cmd


def derivable(world_summary, monitor_summary):
    """The world's values of the keys the monitor reports (radio: the counters it reports)."""
    out = {}
    for k, v in monitor_summary.items():
        out[k] = {c: world_summary['radio'][c] for c in v} if k == 'radio' else world_summary[k]
    return out


@pytest.fixture
def watched(recorded):
    return recorded


def test_live_monitor_summary_equals_the_worlds(watched):
    with open(watched['monitor_file']) as f:
        got = json.load(f)
    assert set(got) == set(SUMMARY_KEYS)
    assert got == derivable(watched['summary'], got)
    assert got['rescued'] >= 1 and got['rescue_steps'] == watched['summary']['rescue_steps']
    out = watched['monitor_output']
    assert f'step {got["steps_run"]} FINISHED: rescued {got["rescued"]}/{got["survivors"]}' in out
    assert 'summary written to' in out
    # the hostile's fakes (test_bags.FAKE_AFTER) were seen, named, and not taken for the end
    fake_step = int(watched['fake_output'].split('fake FINISHED published at step')[1].split()[0])
    assert f'a FINISHED status of step {fake_step} is not believed' in out, out
    assert 'another process publishes as the world' in out
    assert out.count('FINISHED: rescued') == 1


def test_monitor_ctrl_c_prints_and_writes_what_it_saw(tmp_path):
    out = tmp_path / 'nothing.json'
    mon = spawn(monitor_cmd(out), name='monitor-idle')
    wait_for_output(mon, 'monitoring', timeout=30)
    assert stop(mon) == 0, mon.output()
    assert 'did not finish' in mon.output()
    assert json.loads(out.read_text()) == {'steps_run': 0, 'collisions': 0}


def test_monitor_drops_an_unreadable_event_and_keeps_running(tmp_path):
    import rclpy
    from caepso_msgs import msg as msgs
    from caepso_common.qos import PEER_QOS
    out = tmp_path / 'seen.json'
    mon = spawn(monitor_cmd(out), name='monitor-hostile')
    wait_for_output(mon, 'monitoring', timeout=30)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('hostile_events', context=ctx)
        pub = node.create_publisher(msgs.WorldEvents, '/world/events', PEER_QOS)
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() == 0:
            assert time.monotonic() < deadline, 'the monitor never subscribed /world/events'
            time.sleep(0.05)
        bad = msgs.WorldEvents(step=3, events=[msgs.WorldEvent(step=3, kind=200)])   # no such kind
        pub.publish(bad)
        wait_for_output(mon, 'message on /world/events dropped', timeout=30)
        assert mon.poll() is None, mon.output()
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    assert stop(mon) == 0, mon.output()
    assert 'event kind 200 unknown' in mon.output() and '1 unreadable messages dropped' in mon.output()
    assert 'Traceback' not in mon.output()
    assert json.loads(out.read_text())['steps_run'] == 0


@pytest.mark.parametrize('value', ['abc', '-1.0'])
def test_monitor_bad_parameter_is_one_line(value):
    import subprocess
    import helpers
    r = subprocess.run(monitor_cmd('/tmp/x.json') + ['-p', f'drain:={value}'], env=helpers.ros_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'drain' in lines[0] and 'Traceback' not in r.stderr, r.stderr


# ---- the pure summariser --------------------------------------------------------------------------

def _event(step, kind, robot=0, other=-1):
    return {'step': step, 'kind': kind, 'robot_id': robot, 'other_id': other, 'x': 1.0, 'y': 2.0,
            'best_direction': 0, 'positive': False, 'correct': False}


def _survivor(i, state, end_step=0):
    return {'id': i, 'x': 0.0, 'y': 0.0, 'type': 0, 'elimination_step': 900, 'state': state, 'rescued_by': -1,
            'end_step': end_step}


def _status(step, state, rescued=0, eliminated=0, alive=3):
    return {'step': step, 'state': state, 'survivors': 3, 'rescued': rescued, 'eliminated': eliminated,
            'alive': alive, 'steps_per_s': 120.0, 'robots_joined': 2, 'robots_expected': 2,
            'robots_late': [], 'robots_lost': []}


def test_run_summary_from_dicts():
    run = RunSummary()
    run.add_description({'seed': 4, 'noise': 'none', 'scenario': 'homogeneous', 'robot_ids': [0, 1],
                         'robot_types': [0, 0], 'obstacles': [], 'size': 500, 'area_size': 20,
                         'max_steps': 12, 'robot_start': [], 'end_when_done': True})
    run.add_events({'step': 7, 'events': [_event(7, 'collision'), _event(7, 'rescued', 1, 2)]})
    run.add_events({'step': 3, 'events': [_event(3, 'collision', 1)]})          # late: still in step order
    run.add_events({'step': 7, 'events': [_event(7, 'collision'), _event(7, 'rescued', 1, 2)]})  # replayed
    run.add_ground_truth({'step': 8, 'survivors': [_survivor(0, 0), _survivor(1, 2, 9), _survivor(2, 1, 8)]})
    run.add_ground_truth({'step': 0, 'survivors': [_survivor(i, 0) for i in range(3)]})   # older: ignored
    run.add_status(_status(10, from_messages.RUNNING, 1, 1, 1))
    assert not run.finished and not run.settled()
    run.add_radio({'step': 12, 'delivered': 5, 'out_of_range': 1, 'lost': 0, 'rejected_spoofed': 0,
                   'rejected_malformed': 0, 'rejected_stale': 2})
    run.add_status(_status(12, from_messages.FINISHED, 1, 1, 1))
    assert not run.finished and not run.settled()   # a claim until the truth of step 12 is in
    assert run.claims()[0][1] == 'no ground truth of step 12'
    run.add_ground_truth({'step': 12, 'survivors': [_survivor(0, 0), _survivor(1, 2, 9), _survivor(2, 1, 8)]})
    assert run.finished and run.settled() and run.claims() == []
    assert [e['step'] for e in run.events()] == [3, 7, 7]
    assert run.summary() == {'survivors': 3, 'rescued': 1, 'eliminated': 1, 'alive': 1, 'steps_run': 12,
                             'collisions': 2, 'rescue_steps': [8],
                             'radio': {'delivered': 5, 'out_of_range': 1, 'lost': 0, 'rejected_spoofed': 0,
                                       'rejected_malformed': 0, 'rejected_stale': 2},
                             'seed': 4, 'noise': 'none', 'scenario': 'homogeneous', 'robots': 2}
    assert run.status_line() == 'step 12 FINISHED: rescued 1/3, eliminated 1, alive 1, 120 steps/s'
    assert set(run.summary()) == set(SUMMARY_KEYS)
    assert not set(SUMMARY_KEYS) & set(UNKNOWN_KEYS)


def test_every_key_of_an_inprocess_summary_is_carried_or_named_unknown():
    """The in-process engine's summary.json against the two lists (test_bags checks the ros engine's):
    a key the engine adds has to be put in SUMMARY_KEYS or UNKNOWN_KEYS, and the docstring with it."""
    from launch_scripts.engines.inprocess import run_inprocess
    from launch_scripts.swarm import SwarmSpec
    summary, _ = run_inprocess(SwarmSpec(controller='linear').with_world(max_steps=30))
    keys = set(summary) - {'radio'} | {f'radio.{k}' for k in summary['radio']}
    carried = set(SUMMARY_KEYS) - {'radio'} | {f'radio.{k}' for k in from_messages.RADIO_KEYS}
    assert keys <= carried | set(UNKNOWN_KEYS), sorted(keys - carried - set(UNKNOWN_KEYS))


def test_run_summary_without_truth_uses_the_status():
    run = RunSummary()
    assert run.status_line() == 'no status yet'
    run.add_status(_status(0, from_messages.WAITING))
    assert run.status_line().endswith('robots 2/2 joined')
    run.add_status(_status(300, from_messages.RUNNING, 2, 0, 1))
    assert run.summary() == {'survivors': 3, 'rescued': 2, 'eliminated': 0, 'alive': 1, 'steps_run': 300,
                             'collisions': 0}


# ---- a FINISHED status is a claim until the ground truth confirms it --------------------------

def _described(max_steps=100, end_when_done=True):
    run = RunSummary()
    run.add_description({'seed': 1, 'noise': 'none', 'scenario': 'homogeneous', 'robot_ids': [0, 1],
                         'robot_types': [0, 0], 'obstacles': [], 'size': 500, 'area_size': 20,
                         'max_steps': max_steps, 'robot_start': [], 'end_when_done': end_when_done})
    run.add_ground_truth({'step': 0, 'survivors': [_survivor(i, 0) for i in range(3)]})
    return run


def test_a_fake_finished_status_is_not_the_end():
    run = _described()
    run.add_status(_status(57, from_messages.RUNNING, 0, 0, 3))
    run.add_status(_status(57, from_messages.FINISHED, 0, 0, 3))           # the attack: a copy, FINISHED
    assert not run.finished and run.summary()['steps_run'] == 57
    assert run.claims()[0][1] == 'no ground truth of step 57'
    assert 'FINISHED' not in run.status_line()
    run.add_status(_status(100, from_messages.FINISHED, 3, 0, 0))          # "all rescued at max_steps"
    assert not run.finished
    run.add_ground_truth({'step': 57, 'survivors': [_survivor(i, 0) for i in range(3)]})
    assert dict((c['step'], w) for c, w in run.claims())[57].startswith('the world does not end at step 57')
    run.add_status(_status(10**6, from_messages.FINISHED, 3, 0, 0))        # beyond the run: refused outright
    assert run.refused == 1 and run.summary()['steps_run'] == 57
    # the world's honest end: truth of step 100 with the status's counts
    run.add_ground_truth({'step': 100, 'survivors': [_survivor(0, 1, 80), _survivor(1, 2, 90), _survivor(2, 0)]})
    run.add_status(_status(100, from_messages.FINISHED, 1, 1, 1))
    assert run.finished and run.finish()['rescued'] == 1 and run.summary()['steps_run'] == 100
    assert run.summary()['rescued'] == 1 and run.status_line().startswith('step 100 FINISHED: rescued 1/3')
    assert [c['rescued'] for c, _ in run.claims()] == [0, 3]     # the fakes stay claims


def test_an_early_end_needs_no_survivor_alive_and_end_when_done():
    truth = {'step': 40, 'survivors': [_survivor(0, 1, 30), _survivor(1, 2, 35), _survivor(2, 1, 40)]}
    run = _described()
    run.add_ground_truth(truth)
    run.add_status(_status(40, from_messages.FINISHED, 2, 1, 0))
    assert run.finished and run.summary()['steps_run'] == 40
    run = _described(end_when_done=False)   # this world goes on to max_steps
    run.add_ground_truth(truth)
    run.add_status(_status(40, from_messages.FINISHED, 2, 1, 0))
    assert not run.finished


def test_a_finish_contradicted_by_later_messages_is_taken_back():
    run = _described()
    truth = {'step': 40, 'survivors': [_survivor(0, 1, 30), _survivor(1, 2, 35), _survivor(2, 1, 40)]}
    run.add_ground_truth(truth)
    run.add_status(_status(40, from_messages.FINISHED, 2, 1, 0))   # forged together with a truth of its step
    assert run.finished
    run.add_status(_status(41, from_messages.RUNNING, 2, 1, 0))    # ... but the world goes on
    assert not run.finished and 'messages of step 41 came after it' in run.claims()[0][1]
    # a claim at max_steps does not count as a later step: it cannot refute an honest early end
    run = _described()
    run.add_status(_status(100, from_messages.FINISHED, 3, 0, 0))
    run.add_ground_truth(truth)
    run.add_status(_status(40, from_messages.FINISHED, 2, 1, 0))
    assert run.finished and run.finish()['step'] == 40


def test_description_dict_reads_end_when_done():
    from caepso_msgs import msg as msgs
    d = msgs.WorldDescription(max_steps=9, parameters=['seed=1', 'end_when_done=False'])
    assert from_messages.description_dict(d)['end_when_done'] is False
    assert from_messages.description_dict(msgs.WorldDescription(parameters=['seed=1']))['end_when_done'] is True


def test_a_flood_of_distinct_fake_finished_statuses_costs_nothing_later():
    """Every claim kept is looked at on every message (claims(), finish()): a peer publishing
    thousands of distinct fakes must not make each later message slower (the oldest claims go,
    RunSummary.MAX_CLAIMS), and the honest end after the flood is still believed."""
    run = _described()
    for i in range(5000):
        run.add_status(_status(1 + i % 99, from_messages.FINISHED, i % 4, 0, 3))   # steps and counts that vary
    assert len(run.claims()) <= from_messages.MAX_CLAIMS and len(run.claim_steps()) <= from_messages.MAX_CLAIMS
    run.add_ground_truth({'step': 100, 'survivors': [_survivor(0, 1, 80), _survivor(1, 2, 90), _survivor(2, 0)]})
    run.add_status(_status(100, from_messages.FINISHED, 1, 1, 1))
    assert run.finished and run.finish()['step'] == 100
