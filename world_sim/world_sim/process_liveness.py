"""Whether a robot's process is gone, from what its instance names or discovery says of its command writers.

A robot's Join names its instance (host/pid/...). When that names a process on this host, the
operating system alone answers: discovery may still hold the writers of a dead predecessor (a
restarted robot's, up to the lease below) and not yet those of the live robot. For an instance
on another host or of another form, the world reads discovery:

A SIGKILLed robot and a SIGSTOPped one look the same to DDS: neither sends anything, and both keep
their participant, writers and matches until the participant's lease expires (Fast DDS: 20 s,
measured; a liveliness lease of 2 s on the command topic goes "not alive" after 2 s for both). What
tells them apart is the operating system: a stopped process still exists. Fast DDS writes the
creating process's id into every GUID (prefix bytes 2-3: host id, 4-5: the low 16 bits of the pid),
so the world learns from discovery which local process holds robot i's command writer, and a robot
whose every such process is gone (no such pid, or a zombie) is dead: lost at once. Anything
uncertain (a robot on another host, another vendor's GUIDs, a live process with those pid bits, a
writer already forgotten) counts as alive: the robot is then only late, and lost after lost_after
deadlines as before. A spoofing peer can at worst keep a dead robot "alive" (by naming a node
'robot' in its namespace), never make a live one dead.
"""
import os
import socket

_EPROSIMA = b'\x01\x0f'     # Fast DDS's vendor id at the start of its GUIDs: the layout above


def gid_host_pid(gid):
    """(host id bytes, low 16 bits of the pid) of a Fast DDS endpoint GUID, or None for another layout."""
    g = bytes(gid)
    if len(g) < 6 or g[0:2] != _EPROSIMA:
        return None
    return g[2:4], int.from_bytes(g[4:6], 'little')


def pid_bits_alive(low16):
    """Whether a live (not zombie) process exists whose pid has these low 16 bits."""
    try:
        pid_max = int(open('/proc/sys/kernel/pid_max').read())
    except (OSError, ValueError):
        return True
    for pid in range(low16, pid_max + 1, 0x10000):
        try:
            with open(f'/proc/{pid}/stat') as f:
                state = f.read().rsplit(')', 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state not in ('Z', 'X'):
            return True
    return False


def pid_alive(pid):
    """Whether process pid exists and is not a zombie (a stopped process is alive)."""
    try:
        with open(f'/proc/{int(pid)}/stat') as f:
            state = f.read().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError, ValueError):
        return False
    return state not in ('Z', 'X')


def instance_alive(instance, host=None):
    """What a robot instance (caepso_common.joinkey.new_instance: host/pid/time/count) says of its
    process: True when it names this host and a process that runs, False when it names this host
    and a process that no longer runs, None for anything uncertain (another host, another form)."""
    parts = str(instance or '').split('/')
    if len(parts) < 2 or not parts[1].isdigit():
        return None
    if parts[0] != (host or socket.gethostname()):
        return None
    return pid_alive(int(parts[1]))


def instance_gone(instance, host=None):
    """True when the instance names this host and a process that no longer runs; False for a live
    one, and for anything uncertain: only an instance known dead is ever taken for gone."""
    return instance_alive(instance, host) is False


class ProcessLiveness:
    """Asks a node's graph view whether robot i's process is gone (rules in the module docstring)."""

    def __init__(self, node, own_topic='/world/status'):
        self.node = node
        self.own_topic = own_topic     # a topic the node itself publishes: how it learns its host id
        self._host = None

    def _host_id(self):
        if self._host is None:
            me = os.getpid() & 0xFFFF
            for info in self.node.get_publishers_info_by_topic(self.own_topic):
                hp = gid_host_pid(info.endpoint_gid)
                if hp and hp[1] == me and info.node_name == self.node.get_name():
                    self._host = hp[0]
        return self._host

    def robot_gone(self, robot_id, instance=None):
        """True only if robot robot_id's instance (its Join.instance) names a local process that is
        gone, or, for an instance that names no local process, its command writers are all held by
        local processes that are gone. The instance is asked first and, when it names a local
        process, it alone decides: a robot that exits cleanly takes its writers with it, which
        leaves the writers' test with no evidence either way, and a restarted robot whose command
        writer discovery has not reported yet leaves only its dead predecessor's writer there
        until the world hears that participant is gone (its goodbye may be lost: up to the 20 s
        lease), which the writers' test would take for the new robot's death."""
        said = instance_alive(instance) if instance else None
        if said is not None:
            return not said
        host = self._host_id()
        if host is None:
            return False
        ns = f'/robot_{robot_id}'
        infos = [x for x in self.node.get_publishers_info_by_topic(f'{ns}/command')
                 if x.node_name == 'robot' and x.node_namespace == ns]
        if not infos:
            return False         # never seen, or forgotten after the lease: no evidence either way
        for info in infos:
            hp = gid_host_pid(info.endpoint_gid)
            if hp is None or hp[0] != host or pid_bits_alive(hp[1]):
                return False
        return True
