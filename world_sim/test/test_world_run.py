"""The world node's run, pure (core.world_run.WorldRun): what each answer becomes and is counted
as, the lines a closed step says about lost robots, and the summary's own fields."""
from caepso_common.protocol import Command

from world_sim.core.config import WorldConfig
from world_sim.core.world_run import REJOIN_GRACE, WorldRun
from world_sim.node_params import WorldNodeParams


def make_run(**params):
    return WorldRun(WorldConfig(seed=1, robots=3, max_steps=50), WorldNodeParams(**params))


def test_answers_are_taken_or_counted_as_ignored():
    run = make_run()
    assert run.take_outbox(0, 'a message replayed from a previous world') == 'before_start'
    assert run.ignored['before_start'] == 1
    run.started = True
    assert run.running
    assert run.take_command(0, Command(step=0, robot_id=0, vx=0.0, vy=0.0), 0) is True
    assert run.take_command(0, Command(step=0, robot_id=0, vx=0.0, vy=0.0), 0) is False
    assert run.take_command(1, Command(step=7, robot_id=1, vx=0.0, vy=0.0), 0) is False
    assert (run.ignored['command_duplicate'], run.ignored['command_stale']) == (1, 1)


def test_a_closed_step_names_who_was_lost_and_why():
    run = make_run(lost_after=1)
    run.started = True
    run.why_lost[2] = 'left (it said so)'
    run.swarm.leave(2)
    run.take_command(0, Command(step=0, robot_id=0, vx=0.0, vy=0.0), 0)
    result, lines = run.close()
    assert result.lost == (1, 2)
    assert lines == [('warning', 'robot 1 lost after 1 late steps'), ('warning', 'robot 2 lost: left (it said so)')]
    fields = run.summary_fields('done', {0: 'caepso'}, 3)
    assert fields['ended'] == 'done' and fields['reasks'] == 3 and fields['robots_lost'] == [1, 2]
    assert fields['controllers'] == {'0': 'caepso'} and fields['engine'] == 'ros'


def test_the_first_step_after_a_rejoin_waits_the_grace_once():
    run = make_run(lockstep_timeout=0.5)
    assert run.step_timeout(0.5) == 0.5
    run.rejoin_grace = True
    assert run.step_timeout(0.5) == REJOIN_GRACE
    assert run.step_timeout(0.5) == 0.5
    run.rejoin_grace = True
    assert run.step_timeout(2 * REJOIN_GRACE) == 2 * REJOIN_GRACE
