"""`caepso record` and `caepso report BAG` on a real distributed run.

One mission (world + 5 CAEPSO robot processes over DDS, `run_ros`) is recorded by a `caepso record`
process on the same ROS_DOMAIN_ID; the bag is then read offline. The report must give the run's
own rescued/eliminated counts, the same event log, and the positions the run wrote; the bag's
metadata.yaml must list every swarm topic with its type and the QoS its publishers offered.
`ros2 bag info/play` on this bag can only be tried on a machine with ROS 2 Jazzy from apt.
"""
import json
import subprocess
import time

import numpy as np
import pytest
import yaml

from helpers import exe, spawn, stop, wait_for_output

from launch_scripts.cli import bundled_knowledge
from launch_scripts.engine_ros import run_ros
from launch_scripts.processes import DomainLease
from launch_scripts.summary_from_messages import SUMMARY_KEYS
from launch_scripts.swarm import SwarmSpec

ROBOTS = 5
# early eliminations: rescues and eliminations within 1200 steps (about 5 s of stepping here). Not
# shorter: DDS discovery between the recorder and a new process sometimes takes about 3 s, and a
# robot that is gone before the recorder has seen it leaves no topics in the bag.
SPEC = dict(seed=1, max_steps=1200, elimination_min=400, elimination_max=3000, robots=ROBOTS)

WORLD_TOPICS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/world/description': 'caepso_msgs/msg/WorldDescription',
    '/world/ground_truth': 'caepso_msgs/msg/GroundTruth',
    '/world/area_credits': 'caepso_msgs/msg/AreaCredits',
    '/world/status': 'caepso_msgs/msg/WorldStatus',
    '/world/events': 'caepso_msgs/msg/WorldEvents',
    '/world/markers': 'visualization_msgs/msg/MarkerArray',
    '/world/true_credit_map': 'nav_msgs/msg/OccupancyGrid',
    '/world/noisy_credit_map': 'nav_msgs/msg/OccupancyGrid',
    '/radio/stats': 'caepso_msgs/msg/RadioStats',
}
ROBOT_TOPICS = {
    'observation': 'caepso_msgs/msg/Observation',
    'join': 'caepso_msgs/msg/Join',
    'command': 'caepso_msgs/msg/RobotCommand',
    'outbox/knowledge': 'caepso_msgs/msg/KnowledgeShare',
    'outbox/help': 'caepso_msgs/msg/Help',
    'inbox/knowledge': 'caepso_msgs/msg/KnowledgeShare',
    'inbox/help': 'caepso_msgs/msg/Help',
    'state': 'caepso_msgs/msg/RobotState',
    'mask': 'nav_msgs/msg/OccupancyGrid',
    'path': 'nav_msgs/msg/Path',
}


def swarm_topic_types(robots=ROBOTS):
    out = dict(WORLD_TOPICS)
    for i in range(robots):
        out.update({f'/robot_{i}/{name}': t for name, t in ROBOT_TOPICS.items()})
    return out


def free_domain():
    """A ROS domain no other run holds now (run_ros takes it again with DomainLease(domain_id))."""
    lease = DomainLease()
    try:
        return lease.domain_id
    finally:
        lease.release()


def caepso(*args):
    return [exe('launch_scripts', 'caepso'), *args]


def run_swarm(out_dir, watchers, domain):
    """run_ros in `domain` while the watcher processes (already started there) listen; returns the summary."""
    spec = SwarmSpec(controller='caepso', knowledge_file=bundled_knowledge()).with_world(**SPEC)
    summary = run_ros(spec, str(out_dir), domain_id=domain, timeout=120)
    assert summary['domain_id'] == domain, 'another run took the domain in between: rerun'
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(p.poll() is None for p in watchers):
        time.sleep(0.1)
    for p in watchers:   # they end by themselves on FINISHED; stop() only if one did not
        assert stop(p) == 0, p.output()
    return summary


def read_events(path):
    with open(path) as f:
        return [json.loads(line) for line in f]


def monitor_cmd(output):
    return [exe('launch_scripts', 'monitor'), '--ros-args', '-p', f'output:={output}']


@pytest.fixture(scope='session')
def recorded(tmp_path_factory):
    """One real run watched by `caepso record` and a `monitor` (test_monitor.py uses it too)."""
    base = tmp_path_factory.mktemp('bags')
    domain = free_domain()
    bag = base / 'bag'
    env = {'ROS_DOMAIN_ID': domain}
    rec = spawn(caepso('record', '-o', str(bag)), env=env, name='caepso-record')
    mon = spawn(monitor_cmd(base / 'live.json'), env=env, name='monitor-live')
    wait_for_output(rec, 'recording topics matching', timeout=30)
    wait_for_output(mon, 'monitoring', timeout=30)
    summary = run_swarm(base / 'run', [rec, mon], domain)
    assert 'the run is FINISHED' in rec.output()
    report = base / 'report'
    done = subprocess.run(caepso('report', str(bag), '--out', str(report)), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return dict(base=base, bag=bag, run=base / 'run', summary=summary, report=report, report_stdout=done.stdout,
                monitor_output=mon.output(), monitor_file=base / 'live.json')


def test_report_gives_the_runs_counts(recorded):
    with open(recorded['report'] / 'summary.json') as f:
        got = json.load(f)
    want = recorded['summary']
    assert want['rescued'] >= 1 and want['eliminated'] >= 1, 'the scenario should rescue and eliminate'
    assert got['rescued'] == want['rescued'] and got['eliminated'] == want['eliminated']
    for key in SUMMARY_KEYS:
        if key == 'radio':
            assert got['radio'] == {k: want['radio'][k] for k in got['radio']}
            assert set(got['radio']) >= {'delivered', 'out_of_range', 'lost'}
        else:
            assert got[key] == want[key], key
    assert f'rescued {want["rescued"]}/{want["survivors"]}' in recorded['report_stdout']


def test_report_gives_the_runs_events(recorded):
    got = read_events(recorded['report'] / 'events.jsonl')
    want = read_events(recorded['run'] / 'events.jsonl')
    assert len(want) > 0
    assert got == want
    kinds = {e['kind'] for e in got}
    assert {'rescued', 'eliminated'} <= kinds


def test_report_trajectories_are_the_runs_positions(recorded):
    got = np.load(recorded['report'] / 'trajectories.npz')
    want = np.load(recorded['run'] / 'trajectories.npz')
    assert got['positions'].shape == want['positions'].shape
    seen = ~np.isnan(got['positions'])
    # lockstep topics keep 10 messages: a recorder can miss some observations (bag.py); the latched
    # paths fill every path_period-th step (10); whatever the report has is exact
    assert seen[0:500:10].all()
    assert np.array_equal(got['positions'][seen], want['positions'][seen])
    for key in ('robot_ids', 'robot_types', 'obstacles', 'survivors'):
        assert np.array_equal(got[key], want[key]), key
    png = recorded['report'] / 'trajectories.png'
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_metadata_lists_every_swarm_topic_with_type_and_qos(recorded):
    with open(recorded['bag'] / 'metadata.yaml') as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert [p for p in info['relative_file_paths']] == [f['path'] for f in info['files']]
    assert (recorded['bag'] / info['relative_file_paths'][0]).stat().st_size > 0
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    want = swarm_topic_types()
    assert set(topics) == set(want)
    for name, t in topics.items():
        meta = t['topic_metadata']
        assert meta['type'] == want[name], name
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        assert meta['offered_qos_profiles'], name
    for name in ('/world/description', '/world/ground_truth', '/world/status', '/world/markers'):
        offers = topics[name]['topic_metadata']['offered_qos_profiles']
        assert all(q['durability'] == 'transient_local' and q['reliability'] == 'reliable' for q in offers), name
        assert topics[name]['message_count'] >= 1, name
    assert topics['/clock']['topic_metadata']['offered_qos_profiles'][0]['durability'] == 'volatile'
    assert info['message_count'] == sum(t['message_count'] for t in topics.values())


def test_report_of_a_bag_defaults_to_bag_report_and_refuses_non_bags(recorded, tmp_path):
    from launch_scripts.bag import report
    summary, out = report(str(recorded['bag']))
    assert out == str(recorded['bag'] / 'report')
    assert (recorded['bag'] / 'report' / 'summary.json').exists()
    assert summary['steps_run'] == recorded['summary']['steps_run']
    done = subprocess.run(caepso('report', str(tmp_path)), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'not a run or paper directory' in done.stderr


def test_record_refuses_an_existing_bag_and_a_bad_regex(recorded, tmp_path):
    for args in (['-o', str(recorded['bag'])], ['-o', str(tmp_path / 'new'), '--topics', '(']):
        done = subprocess.run(caepso('record', *args), capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def _last_messages(bag, topics):
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    last, stamps = {}, {}
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns):
            msg = last[conn.topic] = reader.deserialize(raw, conn.msgtype)
            stamp = getattr(msg, 'header', None) or msg.markers[0].header
            stamps.setdefault(conn.topic, []).append(stamp.stamp.sec * 10**9 + stamp.stamp.nanosec)
    return last, stamps


def test_visualization_topics_in_the_bag(recorded):
    """The world's markers and credit maps: latched, every publish_period steps, stamped, scaled 0..100."""
    topics = ('/world/markers', '/world/true_credit_map', '/world/noisy_credit_map', '/world/ground_truth')
    last, stamps = _last_messages(recorded['bag'], topics)
    steps = recorded['summary']['steps_run']
    stamp_ns = steps * 100_000_000            # sim time of the last step (step_duration 0.1 s)
    for name in ('/world/true_credit_map', '/world/noisy_credit_map'):
        grid = last[name]
        assert grid.header.frame_id == 'map'
        assert grid.header.stamp.sec * 10**9 + grid.header.stamp.nanosec == stamp_ns
        assert (grid.info.width, grid.info.height, grid.info.resolution) == (25, 25, 20.0)
        data = np.asarray(grid.data)
        assert data.shape == (625,) and data.min() >= 0 and data.max() in (0, 100)
    truth = last['/world/ground_truth']
    true_credit = np.asarray(truth.true_credit)
    want = np.rint(true_credit * 100.0 / true_credit.max()) if true_credit.max() > 0 else 0 * true_credit
    assert np.array_equal(np.asarray(last['/world/true_credit_map'].data), want)
    # every publish_period (10) steps while running, once more at the end; not on every step
    steps_seen = [ns // 100_000_000 for ns in stamps['/world/markers']]
    assert steps_seen[-1] == steps
    assert all(k % 10 == 0 for k in steps_seen[:-1]) and len(set(steps_seen)) == len(steps_seen)
    markers = last['/world/markers'].markers
    by_ns = {}
    for mk in markers:
        by_ns.setdefault(mk.ns, []).append(mk)
        assert mk.header.frame_id == 'map'
        assert mk.header.stamp.sec * 10**9 + mk.header.stamp.nanosec == stamp_ns
    assert len(by_ns['survivors']) == 15 and len(by_ns['robots']) == ROBOTS == len(by_ns['robot_ids'])
    assert [mk.text for mk in by_ns['robot_ids']] == [str(i) for i in range(ROBOTS)]
    assert len(by_ns['obstacles']) == 1 and len(by_ns['obstacles'][0].points) == 50
    assert len(by_ns['grid'][0].points) == 2 * 2 * 26     # 26 lines each way, 2 points a line
    from world_sim.visualization import SURVIVOR_COLOURS
    for mk, s in zip(sorted(by_ns['survivors'], key=lambda m: m.id), truth.survivors):
        assert (mk.pose.position.x, mk.pose.position.y) == (s.position.x, s.position.y)
        assert np.allclose((mk.color.r, mk.color.g, mk.color.b), SURVIVOR_COLOURS[s.state])
    with open(recorded['run'] / 'trajectories.npz', 'rb') as f:
        final = np.load(f)['positions'][-1]
    for mk in by_ns['robots']:
        assert (mk.pose.position.x, mk.pose.position.y) == tuple(final[mk.id])


def test_credit_grid_scaling():
    from world_sim.conversions import sim_time
    from world_sim.visualization import credit_grid
    values = np.zeros((25, 25))
    values[0, 1], values[24, 0] = 4.0, 1.0
    grid = credit_grid(values, 20, sim_time(3, 100_000_000))
    data = np.asarray(grid.data).reshape(25, 25)
    assert data[0, 1] == 100 and data[24, 0] == 25 and data.sum() == 125   # row-major, row 0 = y 0..20
    assert grid.header.stamp.nanosec == 300_000_000 and grid.info.origin.orientation.w == 1.0
    assert set(credit_grid(np.zeros((25, 25)), 20, sim_time(0, 1)).data) == {0}
