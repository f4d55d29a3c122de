"""World.from_layout: a scripted scenario runs by the same code as a seeded one, and a bad layout
gets one clear line. Also the tests' ScriptedWorld, which drives controllers in such a World."""
import numpy as np
import pytest

from caepso_common import protocol
from caepso_common.rng import CONTROLLER, make_rng
from world_sim.core.config import WorldConfig
from world_sim.core.placement import ALIVE, RESCUED
from world_sim.core.world import World

from sim_helpers import G, ScriptedWorld, seeded_random_commands


def cmd(rid, vx, vy, step=0, choice=None):
    return protocol.Command(step, rid, vx, vy, area_choice=choice)


def layout_of(w):
    """The robots, survivors and obstacles of a World, as from_layout takes them."""
    return (list(w.start_positions), [(s.x, s.y, s.type, s.elimination_step) for s in w.survivors],
            [tuple(p) for p in w.obstacles.tolist()])


def trace(w, seed, steps):
    """Observations and events of a World driven by seeded random commands and area choices."""
    gens = {i: make_rng(seed, CONTROLLER, i) for i in w.robot_ids}
    out = [tuple(w.initial_events)]
    for _ in range(steps):
        if w.done:
            break
        obs = [w.observe(i) for i in w.robot_ids]
        cmds = seeded_random_commands(obs, gens)
        out.append((tuple(obs), tuple(w.apply(cmds))))
    return out


@pytest.mark.parametrize('config', [
    WorldConfig(seed=3, size=100, robots=3, survivors=6, obstacles=150, elimination_min=50,
                elimination_max=400, scenario='heterogeneous'),
    WorldConfig(seed=11, noise='illusion-sourced-random', elimination_min=0, elimination_max=300),
])
def test_the_layout_of_a_seeded_world_runs_exactly_as_the_seeded_world(config):
    seeded = World(config)
    laid = World.from_layout(config, *layout_of(World(config)))
    assert trace(laid, config.seed, 400) == trace(seeded, config.seed, 400)
    assert laid.summary() == seeded.summary()
    assert np.array_equal(laid.noisy_credit, seeded.noisy_credit)
    da, db = seeded.description(), laid.description()
    assert {k: v for k, v in da.items() if k != 'params'} == {k: v for k, v in db.items() if k != 'params'}


def test_everything_stands_where_the_layout_says():
    config = WorldConfig(seed=1, robot_types=(0, 1), scenario='heterogeneous')
    w = World.from_layout(config, robots=[(10.5, 20.25), (499.0, 0.0)],
                          survivors=[(12, 22, 1, 700), (14, 20, 0, 0)], obstacles=[(9, 21), (300, 300)])
    assert w.positions() == {0: (10.5, 20.25), 1: (499.0, 0.0)}
    assert w.robot_types == (0, 1)
    assert [(s.id, s.x, s.y, s.type, s.elimination_step) for s in w.survivors] == \
        [(0, 12, 22, 1, 700), (1, 14, 20, 0, 0)]
    assert w.obstacles.tolist() == [[9, 21], [300, 300]]
    # survivor 1's elimination_step 0: gone before step 0, as in a seeded World
    assert [(e.kind, e.other_id) for e in w.initial_events] == [('eliminated', 1)]
    assert (w.config.robots, w.config.survivors, w.config.obstacles) == (2, 2, 2)
    assert w.config.robot_start == (10.5, 20.25, 499.0, 0.0)
    o = w.observe(0)
    assert {(d.kind, d.id) for d in o.detections} == {(protocol.SURVIVOR, 0), (protocol.OBSTACLE, 0)}
    assert o.window_obstacle_share[12] == pytest.approx(1 / 400)
    # robot 0 (type 0) cannot rescue survivor 0 (type 1); robot 1 reaches it and does
    w.set_pose(1, 12.0, 25.0)
    ev = w.apply({})
    assert [(e.kind, e.robot_id, e.other_id) for e in ev] == [('rescued', 1, 0)]
    assert w.survivors[0].state == RESCUED


def test_a_layout_obstacle_blocks_by_the_configs_clearance():
    for clearance, blocked in ((0.5, True), (0.3, False)):
        w = World.from_layout(WorldConfig(obstacle_clearance=clearance), robots=[(100.0, 99.6)],
                              survivors=[(400, 400, 0, 20000)], obstacles=[(101, 100)])
        ev = w.apply({0: cmd(0, 1.0, 0.0)})          # passes 0.4 px from the obstacle
        assert ([e.kind for e in ev] == ['collision']) is blocked
        assert w.positions()[0] == ((100.0, 99.6) if blocked else (101.0, 99.6))


def test_no_survivor_is_a_motion_scenario_over_at_once_unless_asked():
    w = World.from_layout(WorldConfig(), robots=[(5.0, 5.0)])
    assert w.alive == 0 and w.done
    w = World.from_layout(WorldConfig(end_when_done=False, max_steps=3), robots=[(5.0, 5.0)])
    for _ in range(3):
        w.apply({0: cmd(0, 1.0, 0.0)})
    assert w.positions()[0] == (8.0, 5.0) and w.done and w.summary()['survivors'] == 0


@pytest.mark.parametrize('robots, survivors, obstacles, words', [
    ([(500.0, 1.0)], [], [], 'robot_start'),
    ([(float('nan'), 1.0)], [], [], 'robot_start'),
    ([(1.0, 1.0, 0)], [], [], 'every robot must be (x, y)'),
    ([], [], [], 'robots'),
    ([(1.0, 1.0)], [(2.5, 3, 0, 10)], [], 'survivor 0 at (2.5, 3) is not an integer pixel'),
    ([(1.0, 1.0)], [(2, 500, 0, 10)], [], 'survivor 0 at (2, 500) is not an integer pixel'),
    ([(1.0, 1.0)], [(2, 3, 0)], [], 'survivor 0 must be (x, y, type, elimination_step)'),
    ([(1.0, 1.0)], [(2, 3, -1, 10)], [], 'survivor 0 needs an integer type >= 0'),
    ([(1.0, 1.0)], [(2, 3, 0, -1)], [], 'elimination_step in [0,'),
    ([(1.0, 1.0)], [(2, 3, True, 5)], [], 'survivor 0 needs an integer type'),
    ([(1.0, 1.0)], [(2, 3, 0, 10)], [(2, 3)], 'obstacle 0 at (2, 3) shares its pixel'),
    ([(1.0, 1.0)], [], [(4, 4), (4, 4)], 'obstacle 1 at (4, 4) shares its pixel'),
    ([(1.0, 1.0)], [], [(-1, 4)], 'obstacle 0 at (-1, 4) is not an integer pixel'),
])
def test_a_bad_layout_is_one_clear_line(robots, survivors, obstacles, words):
    with pytest.raises(ValueError) as e:
        World.from_layout(WorldConfig(), robots, survivors, obstacles)
    assert words in str(e.value) and '\n' not in str(e.value)


def test_numpy_integers_are_pixels():
    w = World.from_layout(WorldConfig(), [(1.0, 1.0)], [tuple(np.array([7, 8, 0, 99]))],
                          np.array([[3, 4]]))
    assert (w.survivors[0].x, w.survivors[0].elimination_step, w.obstacles.tolist()) == (7, 99, [[3, 4]])
    assert type(w.survivors[0].x) is int


# ---------------------------------------------------------------- the tests' ScriptedWorld

def test_scripted_world_perceives_the_scripted_map_and_lowers_it_on_a_rescue():
    m = [0.0] * (G * G)
    m[12 * G + 12], m[12 * G + 13] = 2.0, 0.5
    sw = ScriptedWorld(m, start=(250.5, 250.5), survivors=[(254, 250, 0), (251, 251, 1)])
    o = sw.observe(robot_id=3)
    assert o.robot_id == 3 and o.window_credit[12] == 2.0 and o.window_credit[13] == 0.5
    assert o.initial_map == tuple(m)
    assert [d.id for d in o.detections] == [0, 1]          # the World's detections
    sw.apply(cmd(0, 1.0, 0.0))
    assert sw.world.survivors[0].state == RESCUED and sw.world.survivors[1].state == ALIVE
    o = sw.observe()
    assert o.window_credit[12] == 1.0 and o.initial_map == () and o.rescued_ids == (0,)
    assert (o.x, o.vx) == (251.5, 1.0) and sw.trace == [(251.5, 250.5)]
