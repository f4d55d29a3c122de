"""world_sim.core.swarm_step.SwarmStep, the one step both engines drive: answers and their verdicts, late,
lost, gone and rejoined robots, realtime mode. Pure: a real World and Radio, no ROS."""
import pytest

from caepso_common.protocol import Command, KnowledgeShare
from world_sim.core.config import WorldConfig
from world_sim.core.radio import Radio
from world_sim.core.swarm_step import SwarmStep
from world_sim.core.world import World

# three robots in radio range of each other (start poses given), far from the map's edge
START = (100.5, 100.5, 120.5, 100.5, 140.5, 100.5)


def swarm(mode='lockstep', lost_after=2, **world):
    config = WorldConfig(seed=4, robots=3, robot_start=START, **world)
    return SwarmStep(World(config), Radio(config), lost_after=lost_after, mode=mode)


def move(s, robot_id, vx=1.0, outbox=0):
    return Command(s.step, robot_id, vx, 0.0), outbox


def share(step, sender, seq=0):
    return KnowledgeShare(step, sender, seq, 1.0, 100.0, 100.0, 1.0)


def answer_all(s, skip=()):
    for i in s.active():
        if i not in skip:
            assert s.add_command(i, *move(s, i)) == 'taken'


def test_verdicts_of_answers_and_the_radios_count_of_wrong_steps():
    s = swarm()
    assert s.add_command(0, *move(s, 0, outbox=1)) == 'taken'
    assert s.add_command(0, *move(s, 0)) == 'duplicate'           # the first answer stands
    assert s.add_command(1, Command(5, 1, 0.0, 0.0), 0) == 'stale'  # not the step under way
    assert s.add_outbox(0, share(0, 0)) == 'taken'
    assert s.add_outbox(0, share(0, 0)) == 'duplicate'            # the same seq again
    assert s.radio.counters['rejected_stale'] == 0
    assert s.add_outbox(0, share(3, 0)) == 'ahead'
    assert s.radio.counters['rejected_stale'] == 1
    assert not s.ready() and s.missing() == [1, 2]
    answer_all(s, skip=(0,))
    assert s.ready()
    result = s.close()
    assert (result.step, result.late, result.lost) == (0, (), ())
    assert s.step == 1
    assert s.add_outbox(0, share(0, 0)) == 'stale'               # a past step now
    assert s.radio.counters['rejected_stale'] == 2
    # the share of step 0 was routed: robots 1 and 2 (in range) get it at step 1
    delivered = s.deliveries()
    assert sorted(delivered) == [1, 2] and all(m.sender_id == 0 for box in delivered.values() for m in box)


def test_a_robot_that_does_not_answer_is_held_still_then_lost_and_can_come_back():
    s = swarm(lost_after=2)
    x0 = s.world.positions()[2]
    answer_all(s, skip=(2,))
    first = s.close()
    assert first.late == (2,) and first.lost == ()
    assert [e.kind for e in first.events if e.robot_id == 2][:1] == ['robot_late']
    assert s.world.positions()[2] == x0 and s.world.positions()[0] != (100.5, 100.5)   # 2 held still
    answer_all(s, skip=(2,))
    second = s.close()
    assert second.lost == (2,) and second.gone == () and 2 in s.lost and s.active() == [0, 1]
    assert not s.rejoin(0)                          # not lost: nothing to come back from
    assert s.rejoin(2) and not s.rejoin(2)          # once
    answer_all(s)                                   # the step under way still runs without it
    third = s.close()
    assert third.rejoined == (2,) and 2 not in s.lost and s.active() == [0, 1, 2]
    joined = [e for e in third.events if e.kind == 'robot_joined']
    assert [(e.robot_id, e.x, e.y) for e in joined] == [(2, *x0)]
    answer_all(s)
    assert s.close().late == ()


def test_a_robot_given_up_is_lost_in_the_step_under_way():
    s = swarm(lost_after=10)
    answer_all(s, skip=(1,))
    assert s.give_up(1) and not s.give_up(0)        # 0 has answered
    assert s.ready()
    result = s.close()
    assert result.late == (1,) and result.lost == (1,) and result.gone == (1,)
    assert s.active() == [0, 2]


def test_every_step_is_recorded_and_a_partial_outbox_of_a_late_robot_is_not_routed():
    s = swarm()
    assert s.add_command(0, *move(s, 0, outbox=2)) == 'taken'
    assert s.add_outbox(0, share(0, 0, seq=0)) == 'taken'          # its second message never comes
    answer_all(s, skip=(0,))
    result = s.close()
    assert result.late == (0,)
    assert s.radio.counters['sent'] == 0 and s.deliveries() == {}
    late = [e for e in s.recorder.event_dicts() if e['kind'] == 'robot_late']
    assert [(e['step'], e['robot_id']) for e in late] == [(0, 0)]


def test_realtime_applies_the_latest_command_and_routes_what_was_sent_since_the_last_step():
    s = swarm(mode='realtime')
    c = Command(0, 0, 1.0, 0.0)
    assert s.add_command(0, c, 0) == 'taken'
    x = s.world.positions()[0][0]
    s.close()
    assert s.world.positions()[0][0] == pytest.approx(x + 1.0)
    s.close()                                       # no new command: the last one stays in force
    assert s.world.positions()[0][0] == pytest.approx(x + 2.0)
    assert s.add_outbox(0, share(0, 0)) == 'taken'  # sent for step 0, while the world is at 2
    assert s.add_outbox(0, share(9, 0, seq=1)) == 'taken'   # a step not reached: never routed
    result = s.close()
    assert result.late == () and s.radio.counters['sent'] == 1
    box = [m for msgs in s.deliveries().values() for m in msgs]
    assert box and all(m.step == 2 for m in box)    # restamped to the step it was routed at


def test_an_unknown_mode_is_one_line():
    with pytest.raises(ValueError, match='invalid mode'):
        swarm(mode='fast')


def test_a_robot_that_leaves_is_lost_when_its_step_closes_answered_or_not():
    s = swarm()
    assert s.leave(1) and not s.leave(1)             # once
    assert s.ready() is False                        # robots 0 and 2 are still waited for
    answer_all(s, skip=(1,))
    assert s.ready()
    r = s.close()
    assert (r.lost, r.gone, r.late) == ((1,), (1,), (1,)) and s.lost == {1}
    # an answered robot that then leaves: its answer stands, and it is lost all the same
    answer_all(s)
    assert s.leave(2)
    r = s.close()
    assert (r.lost, r.late) == ((2,), ()) and s.lost == {1, 2}
    assert s.late_losses == {}                       # leaving costs no deadline: not counted


def test_realtime_loses_only_robots_that_leave_and_takes_them_back():
    s = swarm('realtime')
    s.add_command(0, *move(s, 0))
    assert s.leave(0) and not s.leave(0)
    r = s.close()
    assert r.lost == (0,) and s.lost == {0} and s.active() == [1, 2]
    assert s.rejoin(0)
    r = s.close()
    assert r.rejoined == (0,) and s.active() == [0, 1, 2]
    x0 = s.world.positions()[0][0]
    s.close()
    assert s.world.positions()[0][0] == x0           # its command from before it left is gone


def test_a_robot_lost_after_late_steps_more_than_rejoin_limit_times_stays_lost():
    config = WorldConfig(seed=4, robots=3, robot_start=START)
    s = SwarmStep(World(config), Radio(config), lost_after=1, rejoin_limit=1)
    for k in range(2):
        answer_all(s, skip=(1,))
        r = s.close()
        assert r.lost == (1,)
        if k == 0:
            assert s.rejoin(1)
            answer_all(s)             # robot 1 is taken back when this step closes
            assert s.close().rejoined == (1,)
    assert s.late_losses == {1: 2} and s.given_up == {1}
    assert not s.rejoin(1) and s.lost == {1}
