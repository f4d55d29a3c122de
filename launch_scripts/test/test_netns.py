"""Robots on other hosts: the world and the robots in three network namespaces of this machine.

The test makes three namespaces joined by a bridge (veth pairs; 10.77.0.1-3/24 exist only inside
the namespaces it creates), runs the world in the first, robots 0 and 1 in the second and robot 2
in the third (`ip netns exec NS <command>`), Fast DDS over UDPv4 only (no shared memory between
the "hosts"), and checks that the mission runs across them: every step answered, the robots'
events present, and the run equal to the in-process one. Multicast discovery is used if a UDP
multicast probe crosses the bridge, else ROS_STATIC_PEERS. Everything the test created is removed
in the fixture's teardown, failure or not. It needs root (ip netns): without it the test fails
with a clear message; it is never skipped.
"""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from swarm_harness import command, kinds, read_run, wait_exit
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec, process_list

pytestmark = [pytest.mark.long, pytest.mark.timeout(300)]

SUBNET = '10.77.0'


def ip(*args, ns=None, check=True):
    cmd = (['ip', 'netns', 'exec', ns] if ns else []) + ['ip', *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    if check and r.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)}: {r.stderr.strip()}')
    return r


class Net:
    """Three namespaces on one bridge; remove() undoes everything, whatever was made."""

    def __init__(self, tag):
        self.tag = tag
        self.bridge = f'{tag}br'
        self.names = [f'{tag}{k}' for k in 'wab']       # world, robots 0-1, robot 2
        self.addr = {ns: f'{SUBNET}.{n + 1}' for n, ns in enumerate(self.names)}
        self.made_ns, self.made_links = [], []

    def create(self):
        """Make the bridge, the three namespaces and their veth links (each recorded as made, so
        remove() undoes a half-built net)."""
        ip('link', 'add', self.bridge, 'type', 'bridge')
        self.made_links.append(self.bridge)
        ip('link', 'set', self.bridge, 'type', 'bridge', 'mcast_snooping', '0')
        ip('link', 'set', self.bridge, 'up')
        for n, ns in enumerate(self.names):
            host, inside = f'{self.tag}h{n}', f'{self.tag}n{n}'
            ip('netns', 'add', ns)
            self.made_ns.append(ns)
            ip('link', 'add', host, 'type', 'veth', 'peer', 'name', inside)
            self.made_links.append(host)
            ip('link', 'set', inside, 'netns', ns)
            ip('link', 'set', host, 'master', self.bridge)
            ip('link', 'set', host, 'up')
            ip('link', 'set', 'lo', 'up', ns=ns)
            ip('addr', 'add', f'{self.addr[ns]}/24', 'dev', inside, ns=ns)
            ip('link', 'set', inside, 'up', ns=ns)
            ip('route', 'add', '224.0.0.0/4', 'dev', inside, ns=ns)   # multicast out of that link

    def remove(self):
        """Undo whatever create() made: kill the namespaces' processes, delete namespaces and
        links."""
        for ns in self.made_ns:
            pids = ip('netns', 'pids', ns, check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            ip('netns', 'del', ns, check=False)
        for link in reversed(self.made_links):
            ip('link', 'del', link, check=False)

    def leftovers(self):
        """What is still there of what this Net made (namespace deletion is asynchronous)."""
        deadline = time.monotonic() + 10
        while True:
            listed = ip('netns', 'list', check=False).stdout.split()
            links = ip('-o', 'link', 'show', check=False).stdout
            left = [ns for ns in self.made_ns if ns in listed] + \
                   [link for link in self.made_links if f' {link}:' in links or f' {link}@' in links]
            if not left or time.monotonic() > deadline:
                return left
            time.sleep(0.2)


@pytest.fixture
def net():
    if os.geteuid() != 0:
        pytest.fail('test_netns needs root to create network namespaces (ip netns add): run it as root')
    n = Net(f'cn{os.getpid() % 100000}')
    try:
        try:
            n.create()
        except (RuntimeError, FileNotFoundError) as e:
            pytest.fail(f'cannot build the network namespaces for this test: {e} '
                        f'(needs root and iproute2: apt-get install -y iproute2)')
        yield n
    finally:
        n.remove()
        left = n.leftovers()
        assert not left, f'network namespaces or links left behind: {left}'


PROBE = r'''
import socket, struct, sys, time
grp, port = '239.255.0.77', 7699
if sys.argv[1] == 'recv':
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(('', port))
    s.settimeout(3)
    try:
        s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                     struct.pack('4sl', socket.inet_aton(grp), socket.INADDR_ANY))   # ENODEV: no route
        s.recvfrom(100)
        print('multicast ok')
    except OSError:
        print('no multicast')
else:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
    for _ in range(15):
        try:
            s.sendto(b'probe', (grp, port))
        except OSError:          # no multicast route: unreachable
            pass
        time.sleep(0.1)
'''


def multicast_crosses(net):
    recv = subprocess.Popen(['ip', 'netns', 'exec', net.names[1], sys.executable, '-c', PROBE, 'recv'],
                            stdout=subprocess.PIPE, text=True)
    time.sleep(0.3)
    subprocess.run(['ip', 'netns', 'exec', net.names[0], sys.executable, '-c', PROBE, 'send'], timeout=30)
    out, _ = recv.communicate(timeout=30)
    return 'multicast ok' in out


@pytest.mark.parametrize('discovery', ['as-found', 'no-multicast'])
def test_world_and_robots_in_three_network_namespaces(spawn, tmp_path, net, discovery):
    """as-found: multicast discovery if it crosses the bridge (it does on a plain Linux bridge),
    else static peers; no-multicast: the namespaces lose their multicast route, so only
    ROS_STATIC_PEERS can find the others."""
    # unicast first: the namespaces must reach each other at all
    ok = subprocess.run(['ip', 'netns', 'exec', net.names[0], sys.executable, '-c',
                         f'import socket; s = socket.create_connection(("{net.addr[net.names[1]]}", 9), 2)'],
                        capture_output=True, text=True)
    assert 'No route' not in ok.stderr and 'unreachable' not in ok.stderr, ok.stderr   # refused is fine
    if discovery == 'no-multicast':
        for ns in net.names:
            ip('route', 'del', '224.0.0.0/4', ns=ns)
    multicast = multicast_crosses(net)
    assert not (multicast and discovery == 'no-multicast')
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    if not multicast:
        env['ROS_STATIC_PEERS'] = ';'.join(net.addr.values())
    print(f'\ndiscovery across the namespaces: {"multicast" if multicast else "ROS_STATIC_PEERS"}')

    steps = 400
    spec = SwarmSpec(controller='caepso', world_extra=(('join_timeout', 90.0),)).with_world(
        seed=3, robots=3, max_steps=steps)
    where = {'world': net.names[0], 'robot_0': net.names[1], 'robot_1': net.names[1], 'robot_2': net.names[2]}
    procs = {}
    for ps in process_list(spec, output_dir=str(tmp_path)):
        procs[ps.name] = spawn(['ip', 'netns', 'exec', where[ps.name]] + command(ps), env=env, name=ps.name)
    time.sleep(1.0)
    for ns in net.names:   # each node really runs in its namespace
        pids = set(map(int, ip('netns', 'pids', ns).stdout.split()))
        assert {procs[n].pid for n, w in where.items() if w == ns} <= pids, (ns, pids)
    rc = wait_exit(procs, 180)
    assert rc == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in rc.items() if c}
    summary, events, pos = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == steps
    assert not kinds(events, 'robot_late')
    for i in range(3):
        assert kinds(events, 'knowledge_share', i), f'no event of robot {i}'
        assert f'run ended: robot {i} exits' in procs[f'robot_{i}'].output()
    assert summary['controllers'] == {'0': 'caepso', '1': 'caepso', '2': 'caepso'}
    _, rec = run_inprocess(spec)
    assert events == rec.event_dicts()
    assert np.array_equal(pos, np.asarray(rec.positions))
