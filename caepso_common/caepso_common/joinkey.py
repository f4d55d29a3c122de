"""What a robot tells the world when it joins, so that the world can refuse a robot that would not
run the requested mission: another map or swarm size, other controller parameters or knowledge,
or a second robot with the id of a live one. Pure (no rclpy): used by the robot node,
the world node and the launcher (swarm.py), which must all compute the same thing.

A robot sends (Join.msg) its parameters as name=value lines (controller, every controller
parameter), the sha256 config key of those lines and of its knowledge file's content, and an
instance name new at every start. The world compares the names it also has with its own values
(generic: every WorldConfig field a robot parameter shares the name of, plus swarm_size = robots),
and, when the launcher gave it the expected key, the key. No seed is among them: a robot never
holds the run seed (the world hands it its own, rng.robot_seed, in its observations: SPEC 2.6).
"""
import hashlib
import itertools
import json
import math
import os
import socket
import time

_instances = itertools.count()


def fmt(value):
    """A parameter value as text, the same on both sides (floats by repr: exact), which ROS also
    reads back as the same value and type (the launcher's -p arguments: swarm.ProcessSpec)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (tuple, list)):
        return '[' + ','.join(fmt(v) for v in value) + ']'
    return str(value)


def robot_parameters(controller, params):
    """name=value lines of what determines a robot's decisions besides the seed the world hands it
    (params: a mapping, e.g. asdict)."""
    lines = [f'controller={controller}']
    lines += [f'{k}={fmt(v)}' for k, v in params.items()]
    return lines


def file_sha256(path):
    """sha256 (hex) of a file's content; '' for no file."""
    if not path:
        return ''
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for chunk in iter(lambda: f.read(1 << 16), b''):
            h.update(chunk)
    return h.hexdigest()


def config_key(parameters, knowledge_sha=''):
    """sha256 (hex) of a robot's parameter lines and its knowledge file's content hash."""
    text = json.dumps({'parameters': list(parameters), 'knowledge_sha256': knowledge_sha}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def new_instance():
    """A name for one robot node, different for every start (host, process, time, node count)."""
    return f'{socket.gethostname()}/{os.getpid()}/{time.time_ns()}/{next(_instances)}'


def world_values(config):
    """What the world knows that a robot must agree with: swarm_size and every config field but the
    seed (the world assigns each robot its own, so it has none to check)."""
    from dataclasses import fields
    values = {f.name: getattr(config, f.name) for f in fields(config) if f.name != 'seed'}
    values['swarm_size'] = config.robots
    return values


def _same(text, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return text == fmt(value)
    try:   # by value: an int field on one side and a float one on the other still agree
        return int(text) == value if isinstance(value, int) and text.lstrip('-').isdigit() else \
            math.isclose(float(text), float(value), rel_tol=0.0, abs_tol=0.0)
    except (ValueError, OverflowError):
        return False


def mismatch(parameters, values):
    """None if every line of parameters whose name is in values agrees with it, else one line."""
    for line in parameters:
        name, sep, text = str(line).partition('=')
        if not sep:
            return f'malformed parameter line {str(line)[:60]!r}'
        if name in values and not _same(text, values[name]):
            return f'{name}={text[:40]} where the world has {fmt(values[name])[:40]}'
    return None
