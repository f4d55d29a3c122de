"""`caepso record` and `caepso report BAG` on a real distributed run.

One mission (world + 5 CAEPSO robot processes over DDS, `run_ros`) is recorded by a `caepso record`
process on the same ROS_DOMAIN_ID while a hostile process (tests/nodes/fake_status.py) publishes
fake FINISHED statuses on /world/status mid-run; the bag is then read offline. The recorder must
not stop at the fake, the report must give the run's own rescued/eliminated counts, the same event
log, and the positions the run wrote; the bag's metadata.yaml must list every swarm topic with its
type and the QoS its publishers offered, and the MCAP file must carry what rosbag2 Jazzy writes
(checked with the independent `mcap` / `mcap-ros2-support` readers, from the bag's own schemas).
Damaged and foreign bags (the recorded one cut or corrupted, and small ones written with
small_bag) must be one line and exit 2, a bag cut at the end reports what it holds and says so
(exit 1): test_bag_damage.py.
`ros2 bag info/play` on this bag can only be tried on a machine with ROS 2 Jazzy from apt.
"""
import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

import helpers
from helpers import exe, spawn, stop, wait_for_output

from launch_scripts.knowledge_files import bundled_knowledge
from launch_scripts.engines.ros import run_ros
from launch_scripts.processes import DomainLease
from launch_scripts.summary_from_messages import FINISHED, RADIO_KEYS, SUMMARY_KEYS, UNKNOWN_KEYS
from launch_scripts.swarm import RECORDER_NODE, SwarmSpec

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
    'pose': 'geometry_msgs/msg/PoseStamped',   # the world's, in the robot's namespace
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
    # the world starts step 0 only once the recorder subscribes every topic, as with `caepso run
    # --record` and `ros2 launch ... record:=true`: without it, a recorder slow to discover the
    # topics on a busy machine missed the run's start (CI: no markers before step 270, and the
    # first events absent from the bag's report)
    spec = replace(spec, world_extra=spec.world_extra + (('wait_for_recorder', RECORDER_NODE),))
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


FAKE_STATUS = helpers.ROOT / 'tests' / 'nodes' / 'fake_status.py'
FAKE_AFTER = 300   # the hostile's fake FINISHED comes once the world is at this step


def record_mission(tmp_path_factory):
    """One real run watched by `caepso record` and a `monitor`, with a hostile publishing fake
    FINISHED statuses mid-run: the session fixture `recorded` of tests/conftest.py (test_monitor.py
    and test_play.py use it too)."""
    base = tmp_path_factory.mktemp('bags')
    domain = free_domain()
    bag = base / 'bag'
    env = {'ROS_DOMAIN_ID': domain}
    rec = spawn(caepso('record', '-o', str(bag)), env=env, name='caepso-record')
    mon = spawn(monitor_cmd(base / 'live.json'), env=env, name='monitor-live')
    fake = spawn([sys.executable, str(FAKE_STATUS), '--after', str(FAKE_AFTER)], env=env, name='fake-status')
    wait_for_output(rec, 'recording topics matching', timeout=30)
    wait_for_output(mon, 'monitoring', timeout=30)
    wait_for_output(fake, 'fake status: listening', timeout=30)
    summary = run_swarm(base / 'run', [rec, mon], domain)
    fake_output = fake.output()
    stop(fake)
    assert 'fake FINISHED published at step' in fake_output, fake_output   # the attack did happen
    assert 'the run is FINISHED' in rec.output()
    report = base / 'report'
    done = subprocess.run(caepso('report', str(bag), '--out', str(report)), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return dict(base=base, bag=bag, run=base / 'run', summary=summary, report=report, report_stdout=done.stdout,
                monitor_output=mon.output(), monitor_file=base / 'live.json', domain=domain,
                record_output=rec.output(), fake_output=fake_output)


def test_a_fake_finished_status_does_not_end_the_recording(recorded):
    """The hostile's FINISHED (mid-run, and 'everything rescued at max_steps') is
    not the end: the recorder went on to the world's own end, said why it ignored the fake, and
    the bag's report is the run's, exit 0."""
    fake_step = int(recorded['fake_output'].split('fake FINISHED published at step')[1].split()[0])
    assert fake_step < recorded['summary']['steps_run']
    out = recorded['record_output']
    assert f'a FINISHED status of step {fake_step} is not believed' in out, out
    assert f'the run is FINISHED at step {recorded["summary"]["steps_run"]}' in out, out
    with open(recorded['report'] / 'summary.json') as f:
        got = json.load(f)
    assert got['steps_run'] == recorded['summary']['steps_run']
    assert 'partial' not in recorded['report_stdout']
    # the fakes are in the bag (the report did read them, and did not take them)
    from launch_scripts.bags.reader import open_bag
    with open_bag(recorded['bag']) as b:
        finished = [b.deserialize(raw, t) for _, t, _, raw in b.messages(['/world/status'])]
    finished = [s.step for s in finished if s.state == FINISHED]
    assert fake_step in finished and len(finished) >= 2, finished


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
    # every key of the run's own summary.json is either one the topics carry or one that
    # summary_from_messages names as unknown to them: a new key has to be put in one list or the other
    keys = set(want) - {'radio'} | {f'radio.{k}' for k in want['radio']}
    carried = set(SUMMARY_KEYS) - {'radio'} | {f'radio.{k}' for k in RADIO_KEYS}
    assert keys <= carried | set(UNKNOWN_KEYS), sorted(keys - carried - set(UNKNOWN_KEYS))
    assert not carried & set(UNKNOWN_KEYS)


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
    # lockstep topics keep 10 messages: a recorder can miss some observations (launch_scripts.bags); the latched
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
    from launch_scripts.bags.report import report
    summary, out, problems = report(str(recorded['bag']))
    assert out == str(recorded['bag'] / 'report') and problems == []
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
    # every publish_period (10) steps while running, once more at the end; not on every step. The
    # first may be at any step: a watched topic is built only for a subscriber, and one whose
    # subscription matched after step 0 gets the current state at once (world_node._publish_stale).
    # Not necessarily every one of them: a latched topic keeps one message (depth 1, what RViz
    # needs), so a recorder that fell behind on a busy machine gets the newer one instead (CI saw
    # a gap)
    steps_seen = [ns // 100_000_000 for ns in stamps['/world/markers']]
    assert steps_seen[-1] == steps and steps_seen == sorted(set(steps_seen)), steps_seen
    assert all(k % 10 == 0 for k in steps_seen[1:-1]), steps_seen
    assert len(steps_seen) >= steps // 10 // 2, steps_seen   # most of them: published at that cadence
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
    from caepso_common.conversions import sim_time
    from caepso_common.conversions import area_grid
    values = np.zeros((25, 25))
    values[0, 1], values[24, 0] = 4.0, 1.0
    grid = area_grid(values, 20, sim_time(3, 100_000_000))
    data = np.asarray(grid.data).reshape(25, 25)
    assert data[0, 1] == 100 and data[24, 0] == 25 and data.sum() == 125   # row-major, row 0 = y 0..20
    assert grid.header.stamp.nanosec == 300_000_000 and grid.info.origin.orientation.w == 1.0
    assert set(area_grid(np.zeros((25, 25)), 20, sim_time(0, 1)).data) == {0}


# ---- damaged, foreign and cut bags: one line, exit 2; cut at the end: partial ----

def cli(capsys, *args):
    """`caepso ARGS` in this process (fast: no interpreter start); (exit code, stdout, stderr)."""
    import signal
    from launch_scripts.cli import main
    before = signal.getsignal(signal.SIGTERM)
    try:
        code = main(list(args))
    finally:
        signal.signal(signal.SIGTERM, before)
    out, err = capsys.readouterr()
    return code, out, err


def small_bag(path, messages=3000, period_ns=10_000_000, depth=1, topic='/chatter'):
    """A bag of std_msgs/String written as caepso record writes (no ROS needed): chunks of 1 MB,
    message i ('i xxx...') at period_ns * i, offered reliable and transient local with `depth`."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.typesys import Stores, get_typestore
    from launch_scripts.bags.writer import bag_writer
    store = get_typestore(Stores.ROS2_JAZZY)
    zero = QosTime(0, 0)
    qos = Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=QosReliability.RELIABLE,
              durability=QosDurability.TRANSIENT_LOCAL, deadline=zero, lifespan=zero,
              liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=zero,
              avoid_ros_namespace_conventions=False)
    w = bag_writer(path)
    w.open()
    conn = w.add_connection(topic, 'std_msgs/msg/String', typestore=store, offered_qos_profiles=[qos])
    cls = store.types['std_msgs/msg/String']
    t0 = 1_700_000_000_000_000_000
    for i in range(messages):
        w.write(conn, t0 + i * period_ns, store.serialize_cdr(cls(data=f'{i} ' + 'x' * 500), 'std_msgs/msg/String'))
    w.close()
    return Path(path)


def test_record_refuses_durations_that_are_not_finite_and_positive(tmp_path, capsys):
    for args in (['--duration', 'nan'], ['--duration', '-5'], ['--duration', 'inf'], ['--duration', '0'],
                 ['--drain', '-1'], ['--drain', 'nan'], ['--duration', 'soon']):
        code, _, err = cli(capsys, 'record', '-o', str(tmp_path / 'b'), *args)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and args[0] in lines[0], (args, err)
        assert not (tmp_path / 'b').exists()
    from launch_scripts.bags.recorder import record
    with pytest.raises(ValueError, match='--duration'):
        record(str(tmp_path / 'b'), duration=float('nan'))
    with pytest.raises(ValueError, match='--drain'):
        record(str(tmp_path / 'b'), drain=-1)


# ---- what rosbag2 Jazzy writes, read with an independent MCAP reader -----------

def test_the_bag_is_what_rosbag2_jazzy_writes(recorded):
    """metadata.yaml says ros_distro jazzy; every MCAP channel carries offered_qos_profiles and the
    RIHS01 topic_type_hash (rosbag2_storage_mcap's channel metadata), the same hash as
    metadata.yaml and as the publishers advertised; the `mcap` reader (CRCs checked) decodes every
    message with mcap-ros2-support from the schemas in the file only."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(recorded['bag'] / 'metadata.yaml') as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    assert info['ros_distro'] == 'jazzy'
    meta = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    with open(recorded['bag'] / info['relative_file_paths'][0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(meta)
        for topic, c in channels.items():
            assert set(c.metadata) == {'offered_qos_profiles', 'topic_type_hash'}, topic
            assert c.metadata['topic_type_hash'] == meta[topic]['topic_metadata']['type_description_hash']
            assert c.metadata['topic_type_hash'].startswith('RIHS01_') and len(c.metadata['topic_type_hash']) == 71
            offered = yaml.safe_load(c.metadata['offered_qos_profiles'])
            assert offered == meta[topic]['topic_metadata']['offered_qos_profiles'], topic
            assert summary.schemas[c.schema_id].name == meta[topic]['topic_metadata']['type']
            assert summary.schemas[c.schema_id].encoding == 'ros2msg'
        rosbag2 = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert len(rosbag2) == 1
        assert yaml.safe_load(rosbag2[0].metadata['serialized_metadata'])['ros_distro'] == 'jazzy'
        counts, last = {}, {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            last[channel.topic] = decoded
    assert counts == {t: m['message_count'] for t, m in meta.items() if m['message_count']}
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    with open(recorded['bag'] / info['relative_file_paths'][0], 'rb') as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks)   # corruption is detectable
    status = last['/world/status']
    assert (status.state, status.step, status.rescued) == (2, recorded['summary']['steps_run'],
                                                           recorded['summary']['rescued'])
    assert len(last['/world/description'].robot_ids) == ROBOTS


def test_the_recorded_type_hash_is_the_one_rclpy_advertises(recorded):
    """The hash in the bag is the type's RIHS01 as a publisher advertises it on the graph."""
    import rclpy
    from caepso_msgs import msg as msgs
    from caepso_common.qos import LATCHED_QOS
    with open(recorded['bag'] / 'metadata.yaml') as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    want = {t['topic_metadata']['type']: t['topic_metadata']['type_description_hash']
            for t in info['topics_with_message_count']}
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('hash_probe', context=ctx)
        node.create_publisher(msgs.WorldStatus, '/hash_probe/status', LATCHED_QOS)
        deadline = time.monotonic() + 20
        infos = []
        while not infos and time.monotonic() < deadline:
            infos = node.get_publishers_info_by_topic('/hash_probe/status')
            time.sleep(0.05)
        assert infos and str(infos[0].topic_type_hash) == want['caepso_msgs/msg/WorldStatus']
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
