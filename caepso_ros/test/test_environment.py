"""Environment reduction (SPEC 4.2 b), boundary condition (4.2 f) and suspend factor (4.2 g)."""
import math

import pytest

from caepso_common.protocol import BOUNDARY, EXPLOIT, EXPLORE, AreaChoice

from caepso_ros.core import environment as env
from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import make_controller

from sim_helpers import G, ScriptedWorld, angle_between, drive, known, norm, obs, survivor, window

P = ControllerParams()


# ------------------------------------------------------------------------------- choice rules
def test_best_of_highest_positive_score():
    assert env.best_of([0.0, 1.0, 3.0, 2.0, 0, 0, 0, 0], [0] * 8, 1e-9) == 3
    assert env.best_of([0.0] * 8, [0] * 8, 1e-9) == 0
    assert env.best_of([-1.0] * 8, [5] * 8, 1e-9) == 0


def test_ties_go_to_the_earliest_elimination_time():
    scores = [0, 2.0, 0, 2.0, 0, 2.0, 0, 0]
    assert env.best_of(scores, [0, 900, 0, 300, 0, 600, 0, 0], 1e-9) == 4
    # 0 = no survivor: after every positive elimination time
    assert env.best_of(scores, [0, 0, 0, 0, 0, 600, 0, 0], 1e-9) == 6


def test_then_the_lowest_direction_number():
    scores = [0, 2.0, 0, 2.0, 0, 2.0, 0, 0]
    assert env.best_of(scores, [0, 300, 0, 300, 0, 300, 0, 0], 1e-9) == 2
    assert env.best_of(scores, [0] * 8, 1e-9) == 2
    # credits within the tolerance are ties
    assert env.best_of([0, 2.0, 0, 2.0 + 1e-12, 0, 0, 0, 0], [0, 0, 0, 9, 0, 0, 0, 0], 1e-9) == 4
    assert env.best_of([0, 2.0, 0, 2.0 + 1e-6, 0, 0, 0, 0], [0] * 8, 1e-9) == 4


def test_random_tie_break_option_draws_among_the_tied_only():
    scores = [0, 2.0, 0, 2.0, 0, 2.0, 0, 1.0]
    draws = iter([0.0, 0.5, 0.99])
    got = [env.best_of(scores, [0] * 8, 1e-9, lambda: next(draws)) for _ in range(3)]
    assert got == [2, 4, 6]


def test_window_choice_near_then_far_then_none():
    w = window(0.0, near={3: 1.0}, far={7: 5.0})
    assert env.window_choice(w, known(), 12, 12, 0, 1e-9) == ('near', 3)
    w = window(0.0, far={7: 5.0, 11: 5.0})
    assert env.window_choice(w, known(far={11: 40}), 12, 12, 0, 1e-9) == ('far', 11)
    assert env.window_choice(window(0.0), known(), 12, 12, 0, 1e-9) == (None, 0)
    # off-map neighbours (-1) never count
    w = window(0.0, row=0, col=0)
    assert env.window_choice(w, known(row=0, col=0), 0, 0, 0, 1e-9) == (None, 0)


def test_known_eliminations_come_from_detections_and_are_forgotten_when_gone():
    # SPEC 2.6: the tie-break's elimination times are those of survivors the robot detected
    ctrl = make_controller('aepso', 0, P, 1)
    other = survivor(7, 252.0, 258.0, type=1, elimination_step=900)     # area (12, 12)
    ctrl.step(obs(10, 250.5, 255.5, robot_type=0, detections=[other]), [])
    assert ctrl.known.left(12, 12, 10) == 890
    assert ctrl.known.left(13, 12, 10) == 0            # nothing detected there: nothing known
    # back within detection range, the survivor is no longer detected: someone rescued it
    ctrl.step(obs(11, 252.0, 256.0, robot_type=0), [])
    assert ctrl.known.left(12, 12, 11) == 0
    # and a known survivor past its elimination step is forgotten
    ctrl.step(obs(12, 250.5, 255.5, detections=[survivor(8, 252.0, 258.0, 1, 13)]), [])
    assert ctrl.known.left(12, 12, 12) == 1
    ctrl.step(obs(13, 240.5, 241.0), [])
    assert not ctrl.known.known


def test_targets_of_directions():
    assert env.near_target(12, 12, 1) == (11, 11)
    assert env.near_target(12, 12, 4) == (12, 13)
    assert env.far_target(12, 12, 1) == (10, 10)
    assert env.far_target(12, 12, 9) == (14, 14)


# ------------------------------------------------------------------------------- AEPSO choice
def test_aepso_in_a_zero_area_goes_to_the_best_near_area_and_records_the_choice():
    ctrl = make_controller('aepso', 0, P, 1)
    credit = window(0.0, near={4: 2.0, 6: 2.0, 8: 1.0})
    ctrl.known = known(near={4: 900, 6: 300})    # as if detected earlier: ties by known time
    cmd = ctrl.step(obs(0, 250.5, 250.5, credit=credit), [])
    assert cmd.behaviour == EXPLORE
    assert cmd.area_choice == AreaChoice(12, 12, 6, True)
    assert (cmd.target_row, cmd.target_col) == (13, 12)
    # towards the centre of area (13, 12) = (250, 270) at vmax
    assert norm(cmd.vx, cmd.vy) == pytest.approx(P.vmax)
    assert angle_between(cmd.vx, cmd.vy, 250 - 250.5, 270 - 250.5) < 1e-6


def test_aepso_ties_without_elimination_go_to_the_lowest_direction():
    ctrl = make_controller('aepso', 0, P, 1)
    credit = window(0.0, near={4: 2.0, 6: 2.0, 7: 2.0})
    cmd = ctrl.step(obs(0, 250.5, 250.5, credit=credit), [])
    assert cmd.area_choice.direction == 4


def test_aepso_falls_back_to_the_far_layer_without_an_area_choice_record():
    ctrl = make_controller('aepso', 0, P, 1)
    credit = window(0.0, far={7: 3.0})
    cmd = ctrl.step(obs(0, 250.5, 250.5, credit=credit), [])
    assert cmd.area_choice is None
    assert (cmd.target_row, cmd.target_col) == (12, 14)
    assert norm(cmd.vx, cmd.vy) == pytest.approx(P.vmax)
    assert angle_between(cmd.vx, cmd.vy, 290 - 250.5, 250 - 250.5) < 1e-6


def test_aepso_travels_to_the_chosen_area_then_exploits_it():
    m = [0.0] * (G * G)
    m[12 * G + 13] = 2.0
    world = ScriptedWorld(m, start=(250.5, 250.5))
    ctrl = make_controller('aepso', 0, P, 1)
    cmds = drive(ctrl, world, 15)
    assert cmds[0].area_choice.direction == 4
    i = next(k for k, c in enumerate(cmds) if c.behaviour == EXPLOIT)
    assert all(c.behaviour == EXPLORE and (c.target_row, c.target_col) == (12, 13) for c in cmds[:i])
    assert all(norm(c.vx, c.vy) == pytest.approx(P.vmax) for c in cmds[:i])
    assert world.trace[i - 1][0] >= 260.0          # it entered area (12, 13) first


def test_aepso_without_any_positive_area_keeps_a_random_heading_until_a_new_area():
    world = ScriptedWorld(None, start=(250.5, 250.5))
    ctrl = make_controller('aepso', 0, P, 1)
    cmds = drive(ctrl, world, 60)
    first = math.atan2(cmds[0].vy, cmds[0].vx)
    assert all(norm(c.vx, c.vy) == pytest.approx(P.vmax) for c in cmds)
    assert all(c.area_choice is None for c in cmds)
    k = 0
    areas = [(int(y) // 20, int(x) // 20) for x, y in [(250.5, 250.5)] + world.trace]
    while areas[k + 1] == areas[0]:
        assert math.atan2(cmds[k + 1].vy, cmds[k + 1].vx) == pytest.approx(first)
        k += 1
    # a new area: a new random heading
    assert math.atan2(cmds[k + 1].vy, cmds[k + 1].vx) != pytest.approx(first)


# ------------------------------------------------------------------------------- boundary
def test_near_border_is_strict():
    assert env.near_border(9.99, 250, 500, 10)
    assert not env.near_border(10.0, 250, 500, 10)
    assert env.near_border(250, 490.5, 500, 10)


def test_relocation_heading_is_within_the_angle_of_the_centre():
    for u in (0.0, 0.25, 0.5, 1.0):
        th = env.relocation_heading(5.0, 100.0, 500, 45.0, u)
        assert angle_between(math.cos(th), math.sin(th), 245.0, 150.0) <= 45.0 + 1e-9


@pytest.mark.parametrize('start', [(5.5, 100.5), (300.5, 495.5), (497.0, 3.0)])
def test_boundary_condition_relocates_towards_the_centre_for_boundary_steps(start):
    world = ScriptedWorld(None, start=start)
    ctrl = make_controller('aepso', 0, P, 4)
    cmds = drive(ctrl, world, P.boundary_steps + 1)
    first = cmds[0]
    assert first.behaviour == BOUNDARY
    heading = (first.vx, first.vy)
    assert angle_between(*heading, 250.0 - start[0], 250.0 - start[1]) <= 45.0 + 1e-9
    for c in cmds[:P.boundary_steps]:
        assert c.behaviour == BOUNDARY
        assert norm(c.vx, c.vy) == pytest.approx(P.vmax)
        assert math.atan2(c.vy, c.vx) == pytest.approx(math.atan2(heading[1], heading[0]))
    assert cmds[P.boundary_steps].behaviour != BOUNDARY


def test_no_boundary_relocation_outside_the_margin():
    world = ScriptedWorld(None, start=(10.5, 250.5))
    ctrl = make_controller('aepso', 0, P, 4)
    assert ctrl.step(world.observe(), []).behaviour == EXPLORE


# ------------------------------------------------------------------------------- suspend
def test_suspend_factor_relocates_after_t_suspend_steps_without_a_find():
    world = ScriptedWorld([1.0] * (G * G), start=(250.5, 250.5))   # positive everywhere, nobody there
    ctrl = make_controller('aepso', 0, P, 2)
    cmds = drive(ctrl, world, 300)
    first = next(k for k, c in enumerate(cmds) if c.behaviour == BOUNDARY)
    assert first >= P.t_suspend - 1                 # the counter reached t_suspend at step 99
    c = cmds[first]
    before = cmds[first - 1]
    # idle punishment and the suspend punishment in that step
    assert c.total_punishment - before.total_punishment == pytest.approx(
        P.punish_idle + P.punish_suspend)
    x, y = world.trace[first - 1]
    assert angle_between(c.vx, c.vy, 250.0 - x, 250.0 - y) <= 45.0 + 1e-9
    assert all(k.behaviour == BOUNDARY for k in cmds[first:first + P.boundary_steps])
    assert ctrl.relocations >= 1


def test_without_the_suspend_factor_there_is_no_relocation():
    world = ScriptedWorld([1.0] * (G * G), start=(250.5, 250.5))
    ctrl = make_controller('aepso', 0, P.with_(t_suspend=10 ** 6), 2)
    cmds = drive(ctrl, world, 300)
    assert all(c.behaviour != BOUNDARY for c in cmds)
