"""RobotSession (caepso_ros/session.py), the robot node's protocol state, driven with no ROS at all:
when a step is decided, what a replay, an ask-again and a restarted world are, what is refused and
counted, when joins go out. The same session inside the real node is tested over DDS by
test_robot_node, test_hostile, test_faults and the engines-agree tests."""
from dataclasses import replace

import pytest

from caepso_common.protocol import HELP_REQUEST, Help, KnowledgeShare, Observation
from caepso_ros.core.params import ControllerParams
from caepso_ros.session import JOIN_AT_LEAST_S, JOINS_MATCHED, RobotSession

REJOIN, TIMEOUT = 2.0, 5.0


def session(robot_id=1, controller='random', limit=16, total=4096, now=0.0):
    return RobotSession(robot_id, controller, ControllerParams(swarm_size=3), None, inbox_limit=limit,
                        inbox_buffer=total, rejoin_after=REJOIN, inbox_timeout=TIMEOUT, now=now)


def obs(step, robot_id=1, inbox=0, **kw):
    o = Observation(step=step, robot_id=robot_id, robot_type=0, x=100.0, y=100.0, vx=0.0, vy=0.0,
                    area_row=5, area_col=5, window_credit=(0.0,) * 25, window_obstacle_share=(0.0,) * 25,
                    detections=(), collided=False, rescued_ids=(), inbox_count=inbox)
    return replace(o, **kw) if kw else o


def share(step, sender=0, seq=0):
    return KnowledgeShare(step=step - 1, sender_id=sender, seq=seq, expertness=1.0, best_x=10.0, best_y=10.0,
                          best_fitness=0.0, delivery_step=step)


def run_steps(s, steps, t=0.0):
    for k in steps:
        assert s.observe(obs(k), t).kind == 'accepted'
        assert s.ready()
        s.decide()
        t += 0.01
    return t


def test_a_step_is_decided_once_its_announced_inbox_is_there():
    s = session()
    assert s.observe(obs(0, inbox=2), 0.0).kind == 'accepted'
    assert not s.ready()
    assert s.take_inbox(share(0, sender=0)) is None
    assert not s.ready()
    assert s.take_inbox(share(0, sender=2)) is None
    assert s.ready()
    d = s.decide()
    assert (d.obs.step, d.command.step, d.command.robot_id, d.failure) == (0, 0, 1, None)
    assert (s.next_step, s.decided, s.received, s.pending) == (1, 1, 2, None)


def test_the_same_step_while_deciding_is_a_replay_and_after_answering_an_ask_again():
    s = session()
    assert s.observe(obs(0, inbox=1), 0.0).kind == 'accepted'
    assert s.observe(obs(0, inbox=1), 0.1).kind == 'replay'       # still waiting for its inbox
    s.take_inbox(share(0))
    s.decide()
    assert s.observe(obs(0, inbox=1), 0.2).kind == 'again'        # the world lost the answer
    assert (s.resent, s.decided, s.dropped['replay']) == (1, 1, 2)
    run_steps(s, [1, 2], 0.3)
    assert s.observe(obs(1), 0.4).kind == 'replay'                # older, not the last answered
    assert s.rejected == 0                                        # replays are normal traffic


def test_step_zero_after_a_silence_is_a_new_run_with_a_new_controller():
    s = session()
    t = run_steps(s, [0, 1, 2])
    first = s.controller
    assert s.observe(obs(0), t + 0.5).kind == 'replay'            # a short silence: a replay
    assert s.observe(obs(1), t + 100.0).kind == 'replay'          # only step 0 starts a run
    arrival = s.observe(obs(0), t + REJOIN + 1.0)
    assert (arrival.kind, arrival.expected) == ('new_run', 3)
    assert arrival.silence >= REJOIN
    assert s.controller is not first and s.runs == 2 and s.next_step == 0 and s.ready()


def test_done_and_invalid_observations():
    s = session()
    assert s.observe(obs(0, robot_id=2), 0.0).kind == 'invalid'
    assert s.observe(obs(0, x=float('nan')), 0.0).why == 'non-finite position or velocity'
    assert s.dropped['invalid'] == 2 and not s.joined
    assert s.observe(obs(40, done=True), 0.0).kind == 'done'
    assert s.finished and s.done_step == 40


def test_inbox_refusals_are_counted_by_reason():
    s = session(limit=2)
    run_steps(s, [0, 1])
    assert s.take_inbox(share(1)) == ('stale', '')                # its step is decided
    reason, why = s.take_inbox(share(5, sender=1))
    assert reason == 'invalid' and 'itself' in why                # claims to be this robot
    assert s.take_inbox(share(5, sender=9))[0] == 'invalid'       # no such robot
    assert s.take_inbox(share(5, seq=0)) is None
    assert s.take_inbox(share(5, seq=0)) == ('duplicate', '')
    assert s.take_inbox(share(5, seq=1)) is None
    assert s.take_inbox(share(5, seq=2)) == ('flood', '')         # inbox_limit per sender and step
    help_msg = Help(step=4, kind=HELP_REQUEST, sender_id=2, seq=0, origin_id=2, request_seq=0, helper_id=-1,
                    area_row=1, area_col=1, target_x=30.0, target_y=30.0, survivor_type=0, deadline_step=900,
                    hops=0, delivery_step=5)
    assert s.take_inbox(help_msg) is None
    assert s.dropped == {'invalid': 2, 'stale': 1, 'replay': 0, 'duplicate': 1, 'flood': 1, 'excess': 0,
                         'error': 0}
    assert 'dropped: invalid 2, stale 1, duplicate 1, flood 1' in s.stats_line()


def test_an_overdue_inbox_is_decided_without_the_rest_and_extra_messages_are_excess():
    s = session()
    s.observe(obs(0, inbox=2), 10.0)
    s.take_inbox(share(0))
    assert s.overdue(10.0 + TIMEOUT - 0.1) is None
    assert s.overdue(10.0 + TIMEOUT + 0.1) == (0, 1, 2)
    s.decide()
    s.observe(obs(1, inbox=1), 20.0)
    s.take_inbox(share(1, sender=0))
    s.take_inbox(share(1, sender=2))
    s.decide()
    assert s.dropped['excess'] == 1 and s.overdue(100.0) is None


def test_a_failing_controller_fails_the_run_and_the_robot_holds_still():
    s = session()
    s.observe(obs(0), 0.0)

    def boom(o, inbox):
        raise OverflowError('injected')
    s.controller.step = boom
    d = s.decide()
    assert d.failure and 'controller failed (OverflowError: injected)' in d.failure and s.failure == d.failure
    assert (d.command.vx, d.command.vy, d.command.outbox) == (0.0, 0.0, [])
    s.observe(obs(1), 0.1)
    d = s.decide()                                   # never called again: still holding still
    assert d.failure is None and s.failure and (d.command.vx, d.command.vy) == (0.0, 0.0)
    assert s.dropped['error'] == 1


def test_joins_go_out_until_heard_and_again_after_a_silence():
    s = session(now=100.0)
    assert s.join_due(100.0) == (True, None)         # before the first observation
    s.observe(obs(0), 100.5)
    s.decide()
    assert s.join_due(101.0)[0]                      # the first seconds, whatever happened
    for _ in range(JOINS_MATCHED):
        s.join_sent(True)
    t = 100.0 + JOIN_AT_LEAST_S
    s.observe(obs(1), t)
    s.decide()
    assert s.join_due(t + 0.1) == (False, None)     # joined, heard, the world talking
    due, silence = s.join_due(t + REJOIN + 0.5)     # the world went quiet
    assert due and silence == pytest.approx(REJOIN + 0.5)
    assert s.join_due(t + REJOIN + 1.0) == (True, None)   # told once per silence
    s.observe(obs(2), t + 5.0)
    assert s.join_due(t + 5.1) == (False, None)


def test_the_controller_is_built_with_the_seed_the_world_hands_and_another_seed_is_a_new_run():
    s = session()
    assert s.controller is None and s.seed is None        # no seed of its own: none before a run
    assert s.observe(obs(0, rng_seed=11), 0.0).kind == 'accepted'
    assert (s.seed, s.controller.seed) == (11, 11)
    s.decide()
    first = s.controller
    assert s.observe(obs(1, rng_seed=11), 0.1).kind == 'accepted' and s.controller is first
    s.decide()
    # a world restarted with another run seed: a new run at once, whatever the step and silence
    arrival = s.observe(obs(5, rng_seed=12), 0.2)
    assert arrival.kind == 'new_run' and (s.seed, s.controller.seed, s.runs) == (12, 12, 2)
    assert s.controller is not first and s.pending.step == 5


def test_after_the_end_of_a_run_the_next_observation_starts_a_new_run_even_with_the_same_seed():
    """A world that stays up (missions by action) ends a run with a done observation and starts the
    next at step 0 at once, possibly with the same seed: a new run from scratch, never a replay of
    the step answered last, and the controller built with the mission's length."""
    s = session()
    assert s.observe(obs(0, rng_seed=11, run_steps=300), 0.0).kind == 'accepted'
    assert s.controller.params.max_steps == 300
    s.decide()
    first = s.controller
    assert s.observe(obs(1, rng_seed=11, done=True), 0.1).kind == 'done' and s.finished
    arrival = s.observe(obs(0, rng_seed=11, run_steps=40), 0.15)        # well inside rejoin_after
    assert arrival.kind == 'new_run' and not s.finished and s.runs == 2
    assert s.controller is not first and s.controller.seed == 11 and s.controller.params.max_steps == 40
    assert s.ready() and s.decide().command.step == 0
    # the same observation again is still a replay of the step answered, within the new run
    assert s.observe(obs(0, rng_seed=11, run_steps=40), 0.2).kind == 'again'


def test_run_steps_bounds_the_observed_step_and_zero_keeps_the_robots_own_max_steps():
    s = session()
    assert s.observe(obs(25000, rng_seed=3, run_steps=30000), 0.0).kind == 'accepted'
    assert s.controller.params.max_steps == 30000
    t = session()
    assert t.observe(obs(25000, rng_seed=3), 0.0).kind == 'invalid'     # the parameter's 20000
    assert t.observe(obs(0, rng_seed=3), 0.1).kind == 'accepted' and t.controller.params.max_steps == 20000


def test_a_controller_failure_fails_its_run_only_not_the_next_mission():
    s = session()
    s.observe(obs(0, rng_seed=4), 0.0)
    s.controller.step = lambda o, inbox: 1 / 0
    assert s.decide().failure and s.failure
    assert s.observe(obs(1, rng_seed=4, done=True), 0.1).kind == 'done'
    assert s.observe(obs(0, rng_seed=4), 0.2).kind == 'new_run' and s.failure is None
    decision = s.decide()
    assert decision.failure is None and s.failure is None
