"""The information boundary (docs/SPEC.md 2.6): nothing of the world's ground truth reaches a robot.

A robot may know the noisy credits of its window, what it detects within the detection radius,
what peers tell it, its own pose and history, the public static map (obstacles) and its knowledge
file. These tests catch a leak such as a noise-free per-area elimination time in every
observation (with which a controller following it rescues every survivor):

1. Two worlds whose survivors differ only in what no robot can perceive (their elimination steps,
   away from every robot's detection radius) give every robot the same observations.
2. A "leak probe" that steers by any window field other than the credit (every such field the
   Observation has, found by introspection, so a field added later is probed too) rescues no more
   survivors than the credit-blind random walk on the same seeds.
"""
import math
import time
from dataclasses import fields, replace

import numpy as np
import pytest

from caepso_ros.core import registry
from caepso_ros.core.baselines import RandomController, detected_obstacles
from caepso_ros.core.motion import steer
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec
from caepso_common import grid, illusion, protocol
from world_sim.core.config import WorldConfig
from caepso_common.protocol import EXPLORE, SURVIVOR
from world_sim.core.placement import ALIVE
from world_sim.core.world import World

# Window fields of the Observation other than the noisy credit: what a probe may try to exploit.
PROBED = [f.name for f in fields(protocol.Observation)
          if f.name.startswith('window_') and f.name != 'window_credit']


def hidden_difference_worlds(seed):
    """Two worlds of one seed: the same placement and credits, other elimination steps."""
    a = World(WorldConfig(seed=seed, elimination_min=5000, elimination_max=20000))
    b = World(WorldConfig(seed=seed, elimination_min=15000, elimination_max=19000))
    return a, b


def test_the_two_worlds_differ_only_in_what_no_robot_perceives():
    a, b = hidden_difference_worlds(3)
    assert [(s.x, s.y, s.type) for s in a.survivors] == [(s.x, s.y, s.type) for s in b.survivors]
    assert [s.elimination_step for s in a.survivors] != [s.elimination_step for s in b.survivors]
    assert (a.noisy_credit == b.noisy_credit).all()
    assert (a.elimination_left() != b.elimination_left()).any()   # the ground truth differs


@pytest.mark.parametrize('seed', [3, 11])
def test_survivors_differing_outside_detection_give_identical_observations(seed):
    a, b = hidden_difference_worlds(seed)
    r = a.config.detection_radius
    for step in range(60):
        for rid in a.robot_ids:
            oa, ob = a.observe(rid), b.observe(rid)
            near = [s for s in a.survivors
                    if s.state == ALIVE and math.hypot(s.x - oa.x, s.y - oa.y) <= r]
            if near:     # a detected survivor's elimination step is perceived: it may differ
                continue
            assert oa == ob, f'robot {rid} at step {step} perceives something it cannot detect'
        # the same moves in both worlds (a fixed pattern, no controller): they stay in step
        moves = {rid: protocol.Command(step, rid, 0.7 * math.cos(rid + step / 9.0),
                                       0.7 * math.sin(rid + step / 9.0), EXPLORE)
                 for rid in a.robot_ids}
        a.apply(moves)
        b.apply(moves)


def test_a_detected_survivor_carries_its_elimination_step():
    w = World(WorldConfig(seed=5))
    s = w.survivors[0]
    w.set_pose(0, s.x + 2.0 if s.x < 490 else s.x - 2.0, s.y)
    dets = [d for d in w.observe(0).detections if d.kind == SURVIVOR]
    assert [(d.id, d.elimination_step) for d in dets if d.id == s.id] == [(s.id, s.elimination_step)]


class LeakProbe(RandomController):
    """Steers to the window area where one non-credit field is highest, every 20 steps, and to any
    survivor it detects; otherwise the random walk. If that field carried survivor information it
    would rescue more than the random walk (a window elimination-time field: all of them)."""
    name = 'leakprobe'
    field = None

    def step(self, obs, inbox):
        """One decision: head for the window area where `field` is highest every 20 steps, or for a
        detected survivor; else the random walk."""
        if obs.done:
            return self._hold(obs)
        self._book(obs, inbox)
        p = self.params
        obst = detected_obstacles(obs)
        surv = [(d.x, d.y) for d in obs.detections
                if d.kind == SURVIVOR and d.survivor_type == obs.robot_type]
        if surv:
            vx, vy = steer(obs.x, obs.y, surv[0][0], surv[0][1], p.vmax, obst, 0.25)
            return self._command(obs, vx, vy, EXPLORE)
        if obs.step % 20 == 0 or getattr(self, '_goal', None) is None:
            values = getattr(obs, self.field)
            top = max(values)
            best = [k for k, v in enumerate(values) if v == top and k != grid.WINDOW_CENTER]
            if top > 0 and best:
                dr, dc = grid.WINDOW_OFFSETS[best[int(self.uniform() * len(best)) % len(best)]]
                a = p.area_size
                self._goal = ((obs.area_col + dc + 0.5) * a, (obs.area_row + dr + 0.5) * a)
            else:
                self._goal = None
        if self._goal is not None:
            vx, vy = steer(obs.x, obs.y, self._goal[0], self._goal[1], p.vmax, obst, 0.25)
            if abs(vx) + abs(vy) > 0:
                return self._command(obs, vx, vy, EXPLORE)
        return super().step(obs, inbox)


# The credit-blind walk's total, once per session: both probe tests compare with the same walk on
# the same seeds (it does not depend on the probe or on the leak they patch in).
_WALK = {}


def random_walk_rescued(seeds, steps):
    key = (tuple(seeds), steps)
    if key not in _WALK:
        _WALK[key] = rescued('random', seeds, steps)
    return _WALK[key]


def rescued(controller, seeds, steps):
    total = 0
    for seed in seeds:
        spec = SwarmSpec(controller=controller).with_world(seed=seed, max_steps=steps)
        summary = run_inprocess(spec)[0]
        # a probe that crashed rescues nobody: that would pass the no-leak test and fail the power test
        assert summary['ended'] == 'done', summary.get('failure')
        total += summary['rescued']
    return total


@pytest.mark.parametrize('field', PROBED)
def test_a_probe_of_every_non_credit_window_field_rescues_no_more_than_the_random_walk(field, monkeypatch):
    probe = type(f'LeakProbe_{field}', (LeakProbe,), {'field': field, 'name': 'leakprobe'})
    monkeypatch.setitem(registry.CONTROLLERS, 'leakprobe', probe)
    seeds, steps = (2001, 2002, 2003, 2004), 6000
    base = random_walk_rescued(seeds, steps)
    found = rescued('leakprobe', seeds, steps)
    # 60 survivors in all: a field that located them would rescue most (the leak gave all 60);
    # the margin is the spread between two credit-blind walks, not a tuned number
    assert found <= base + 6, f'{field}: probe rescued {found} of 60, random walk {base}'


def test_the_probe_finds_a_leak_when_there_is_one(monkeypatch):
    """The probe test's power: give a window field the true credits (a deliberate leak, as a
    window elimination-time field would be) and the same probe rescues far more than the walk."""
    seeds, steps = (2001, 2002, 2003, 2004), 6000
    base = random_walk_rescued(seeds, steps)    # the honest world's walk: before the leak is patched in
    orig = World.observe

    def leaky(self, robot_id, inbox_count=0):
        o = orig(self, robot_id, inbox_count)
        g = self.grid
        truth = tuple(float(self.true_credit[o.area_row + dr, o.area_col + dc])
                      if 0 <= o.area_row + dr < g and 0 <= o.area_col + dc < g else -1.0
                      for dr, dc in grid.WINDOW_OFFSETS)
        # replace(), not a field-by-field copy: a copy that forgot a field added later (the
        # robot's seed, the run's length) would test a broken robot instead of a leak
        return replace(o, window_obstacle_share=truth)

    monkeypatch.setattr(World, 'observe', leaky)
    probe = type('LeakProbe_leak', (LeakProbe,), {'field': 'window_obstacle_share', 'name': 'leakprobe'})
    monkeypatch.setitem(registry.CONTROLLERS, 'leakprobe', probe)
    assert rescued('leakprobe', seeds, steps) > base + 6


# ---- the noise itself: what the step-0 map and the window credits give away (SPEC 2.3) --------
INVERSE_SEEDS = tuple(range(7101, 7111))
# a run short enough for a test, with eliminations inside it
TIMING = dict(elimination_min=300, elimination_max=1400, max_steps=1500, end_when_done=False)
PROBE_WINDOW = 40


def inverse_precision_recall(noise):
    """Precision and recall of the survivor areas solved from the step-0 map at nominal constants."""
    tp = found = total = 0
    for seed in INVERSE_SEEDS:
        config = WorldConfig(seed=seed, noise=noise)
        world = World(config)
        t_hat = illusion.invert(np.array(world.noisy_credit), config.noise_a, config.noise_b, config.illusion_warmup)
        truth = np.array(world.true_credit) > 0
        tp += int(((t_hat >= 0.5) & truth).sum())
        found += int((t_hat >= 0.5).sum())
        total += int(truth.sum())
    return tp / max(found, 1), tp / total


def timing_hits(noise, seeds=(7201, 7202, 7203, 7204)):
    """(hits, trials): a still robot one area east of a survivor it never detects names the step
    of the largest second difference of its window's summed credit, within +-PROBE_WINDOW steps of
    the elimination; a hit is within one step of it."""
    hits = trials = 0
    for seed in seeds:
        config = WorldConfig(seed=seed, noise=noise, **TIMING)
        world = World(config)
        history = [np.array(world.noisy_credit)]
        while not world.done:
            world.apply({})
            history.append(np.array(world.noisy_credit))
        h = np.array(history)
        for s in world.survivors:
            te = s.end_step
            if s.rescued_by >= 0 or not PROBE_WINDOW + 2 <= te < len(h) - PROBE_WINDOW - 2:
                continue
            r, c = s.y // config.area_size, min(s.x // config.area_size + 1, world.grid - 1)
            win = h[:, max(r - 2, 0):r + 3, max(c - 2, 0):c + 3].sum(axis=(1, 2))
            lo, hi = te - PROBE_WINDOW, te + PROBE_WINDOW
            d2 = np.abs(win[lo + 1:hi + 2] - 2 * win[lo:hi + 1] + win[lo - 1:hi])
            trials += 1
            hits += int(abs(lo + int(np.argmax(d2)) - te) <= 1)
    return hits, trials


def test_the_step0_map_of_the_deterministic_readings_inverts_exactly():
    """The probe's power: under illusion-sourced the Eq. 7 inverse names every survivor area."""
    assert inverse_precision_recall('illusion-sourced') == (1.0, 1.0)


def test_the_default_noise_step0_map_does_not_invert():
    """Under the default noise the inverse at nominal constants falls far short (measured on other
    seeds: precision 0.04, recall 0.60)."""
    assert WorldConfig().noise == 'illusion-uncertain'
    precision, recall = inverse_precision_recall(WorldConfig().noise)
    assert precision < 0.3 and recall < 0.9, (precision, recall)


def test_window_credits_name_an_unperceived_elimination_under_the_sourced_reading():
    hits, trials = timing_hits('illusion-sourced')
    assert trials >= 10 and hits >= 0.9 * trials, (hits, trials)


def test_window_credits_do_not_name_an_unperceived_elimination_under_the_default():
    """No better than chance (3 of 2 * 40 + 1 steps count as a hit: 0.037); measured 2 of 75."""
    hits, trials = timing_hits(WorldConfig().noise)
    assert trials >= 10
    assert hits <= 0.037 * trials + 3, (hits, trials)


# ---- the run seed never reaches a robot (SPEC 2.6) --------------------------------------------
# World(WorldConfig(seed=...)) rebuilds every survivor from the run seed, so no integer a robot is
# handed may be it, nor any other seed that gives the run's survivors. The probe collects every
# integer a robot holds (its node's parameters as `ros2 param dump` gives them, every field of
# every observation it gets, its controller's attributes after deciding them, digit runs of its
# strings included) and tries each as a world seed.

SEED_RUN = 4077        # not a default anywhere: a parameter equal to it would be a leak
SEED_SPEC = SwarmSpec(controller='aepso', world_extra=(('join_timeout', 60.0),)).with_world(
    seed=SEED_RUN, robots=2, max_steps=40, end_when_done=False)


def _integers(value, out, seen, depth=0):
    """Add every integer in value (recursively: containers, numpy arrays and generators, message
    and dataclass fields, object attributes, digit runs of strings, integral floats) to out."""
    import re
    import numpy as np
    if depth > 8 or id(value) in seen:
        return
    if isinstance(value, (bool, np.bool_)) or value is None:
        return
    if isinstance(value, (int, np.integer)):
        out.add(int(value))
        return
    if isinstance(value, (float, np.floating)):
        if math.isfinite(value) and float(value).is_integer():
            out.add(int(value))
        return
    if isinstance(value, (str, bytes)):
        text = value.decode(errors='replace') if isinstance(value, bytes) else value
        out.update(int(d) for d in re.findall(r'\d+', text))
        return
    seen.add(id(value))
    if isinstance(value, np.ndarray):
        flat = np.unique(value.ravel()) if value.dtype.kind in 'iufb' else value.ravel()
        for v in flat.tolist():
            _integers(v, out, seen, depth + 1)
    elif isinstance(value, dict):
        for k, v in value.items():
            _integers(k, out, seen, depth + 1)
            _integers(v, out, seen, depth + 1)
    elif isinstance(value, (list, tuple, set, frozenset)) or type(value).__name__ == 'array':
        for v in value:
            _integers(v, out, seen, depth + 1)
    elif isinstance(value, np.random.Generator):
        _integers(value.bit_generator.state, out, seen, depth + 1)
        _integers(value.bit_generator.seed_seq.entropy, out, seen, depth + 1)
    elif hasattr(value, 'get_fields_and_field_types'):        # a ROS message
        for name in value.get_fields_and_field_types():
            _integers(getattr(value, name), out, seen, depth + 1)
    elif hasattr(value, '__dict__') or hasattr(value, '__slots__'):
        names = list(getattr(value, '__dict__', {}))
        for cls in type(value).__mro__:
            names += [s for s in getattr(cls, '__slots__', ()) if isinstance(s, str)]
        for name in names:
            _integers(getattr(value, name, None), out, seen, depth + 1)


def _survivors(seed, config=SEED_SPEC.world):
    from dataclasses import replace
    return [(s.x, s.y, s.type) for s in World(replace(config, seed=seed)).survivors]


def _rebuilders(integers):
    """The integers that, as a world seed, give the run's survivors."""
    truth = _survivors(SEED_RUN)
    return sorted(v for v in integers if v >= 0 and _survivors(v) == truth)


def test_the_seed_probe_finds_the_run_seed_when_a_robot_holds_it():
    """The probe's power: a controller built with the run seed, as before SPEC 2.6's rule, holds
    an integer that rebuilds the survivors."""
    ctrl = registry.make_controller('aepso', 0, SEED_SPEC.controller_params(), SEED_RUN)
    found = set()
    _integers(ctrl, found, set())
    assert _rebuilders(found) == [SEED_RUN]


def test_two_robots_of_a_run_get_their_own_seeds_never_the_run_seed():
    from caepso_common import rng
    from launch_scripts.engines.inprocess import make_swarm
    _, _, controllers = make_swarm(SEED_SPEC)
    seeds = [controllers[i].seed for i in sorted(controllers)]
    assert seeds == [rng.robot_seed(SEED_RUN, i) for i in sorted(controllers)]
    assert len(set(seeds)) == len(seeds) and SEED_RUN not in seeds
    found = set()
    _integers(controllers, found, set())
    assert SEED_RUN not in found and _rebuilders(found) == []


def test_nothing_a_ros_robot_is_handed_rebuilds_the_world(tmp_path, context):
    """Real processes (`ros2 run` command lines of the launchers): robot 0's parameters as
    `ros2 param dump` prints them, then every observation robots 0 and 1 get in the whole run and
    the robot's own session and controller driven with robot 0's: no integer rebuilds the world."""
    import yaml
    import helpers
    from caepso_common import conversions, rng
    from caepso_common.qos import LOCKSTEP_QOS
    from caepso_msgs import msg as msgs
    from caepso_ros.session import RobotSession
    from swarm_harness import start_swarm, wait_exit
    helpers.require_ros2_tools()     # `ros2 param dump` reads robot 0's parameters
    procs = start_swarm(helpers.spawn, SEED_SPEC, tmp_path, only=('robot_0', 'robot_1'))
    node = rclpy_node(context)
    got = {0: [], 1: []}
    for i in got:
        node.create_subscription(msgs.Observation, f'/robot_{i}/observation', got[i].append, LOCKSTEP_QOS)
    try:
        dumped = None
        deadline = time.monotonic() + 60
        while dumped is None and time.monotonic() < deadline:
            tool = helpers.spawn(['ros2', 'param', 'dump', '--no-daemon', '--spin-time', '3', '/robot_0/robot'],
                                 name='ros2-param-dump')
            tool.wait(timeout=40)
            text = tool.output()
            if 'ros__parameters' in text:
                dumped = yaml.safe_load(text[text.index('/robot_0/robot:'):])
        assert dumped, 'ros2 param dump /robot_0/robot never answered'
        assert 'seed' not in dumped['/robot_0/robot']['ros__parameters']
        procs.update(start_swarm(helpers.spawn, SEED_SPEC, tmp_path, only=('world',)))
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        wait_exit(procs, 120, spin=lambda: executor.spin_once(timeout_sec=0.05))
        for _ in range(20):
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
    finally:
        for p in procs.values():
            helpers.stop(p)
    assert all(got.values()) and any(o.done for o in got[0]), {i: len(v) for i, v in got.items()}
    handed = {i: {o.rng_seed for o in got[i]} for i in got}
    assert handed == {i: {rng.robot_seed(SEED_RUN, i)} for i in got}
    assert handed[0] != handed[1] and SEED_RUN not in handed[0] | handed[1]
    params = SEED_SPEC.controller_params()
    session = RobotSession(0, 'aepso', params, None, inbox_limit=16, inbox_buffer=4096, rejoin_after=2.0,
                           inbox_timeout=5.0, now=0.0)
    for k, msg in enumerate(got[0]):
        session.observe(conversions.observation_from_msg(msg), float(k))
        if session.pending is not None:
            session.decide()
    # a replay has no inbox: a step that announced peer messages waits them out, so not every step
    # is decided; the controller must still have run most of the mission
    assert session.decided >= SEED_SPEC.world.max_steps // 2, session.decided
    found = set()
    _integers(dumped, found, set())
    _integers(got, found, set())
    _integers(session, found, set())
    assert SEED_RUN not in found
    assert _rebuilders(found) == [], 'a robot was handed a seed that rebuilds the survivors'


def rclpy_node(context):
    import rclpy
    return rclpy.create_node('seed_probe', context=context)
