"""caepso_common.validation on maps other than the default 500 px / 25 x 25: a check must judge
positions and area indices on the map of the run, or honest messages of a larger map are refused
(knowledge sharing silently stops) and off-map ones of a smaller map get through (and raise in
the world model)."""
import pytest

from world_sim.core.config import WorldConfig
from caepso_common.protocol import SELF_OBSERVATION, AreaChoice, Command, KnowledgeShare, MaskCell
from caepso_common.validation import check_command, check_peer
from world_sim.core.world import World
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec


def share(best_x=10.0, index=0):
    return KnowledgeShare(step=1, sender_id=0, seq=0, expertness=1.0, best_x=best_x, best_y=10.0,
                          best_fitness=0.0, cells=(MaskCell(index, 0.0, SELF_OBSERVATION),))


def test_knowledge_share_is_judged_on_the_runs_map():
    # a 1000 px map of 20 px areas: 50 x 50 = 2500 cells
    assert check_peer(share(best_x=900.0), 5, 1000, 50) is None
    assert check_peer(share(index=2000), 5, 1000, 50) is None
    assert 'outside the map' in check_peer(share(best_x=900.0), 5, 500, 25)  # the default map: 500 px
    assert 'outside 0..624' in check_peer(share(index=2000), 5, 500, 25)
    assert 'outside 0..99' in check_peer(share(index=100), 5, 200, 10)     # 200 px: 10 x 10


def test_command_area_choice_is_judged_on_the_runs_grid():
    cmd = Command(step=0, robot_id=0, vx=0.0, vy=0.0, area_choice=AreaChoice(12, 3, 1, True))
    assert check_command(cmd, 5, 25) is None                   # inside 25 x 25
    assert 'outside the grid' in check_command(cmd, 5, 10)     # a 200 px map has 10 x 10 areas
    # what the check keeps out: the world model refuses it loudly
    world = World(WorldConfig(seed=1, size=200, robots=5, survivors=3, obstacles=5))
    with pytest.raises(ValueError):
        world.apply({i: (cmd if i == 0 else Command(step=0, robot_id=i, vx=0.0, vy=0.0))
                     for i in world.robot_ids})


def test_a_larger_map_keeps_its_knowledge_sharing():
    # 1000 px, 50 x 50 areas: shares carry cell indices above 624 and bests beyond 500 px
    spec = SwarmSpec(controller='caepso').with_world(seed=3, size=1000, max_steps=400)
    summary, _ = run_inprocess(spec)
    radio = summary['radio']
    assert radio['sent'] > 0 and radio['rejected_malformed'] == 0, radio
