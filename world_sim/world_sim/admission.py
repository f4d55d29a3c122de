"""Whether the world lets a robot's join in, pure (no ROS): the rules, in the order checked.

A join is refused when it claims another robot's id than its topic's, declares a robot type the
world does not give that id (the scenario decides what each robot can rescue), comes from a second
live robot with the id of a joined one (the two would answer the same observations on the same
topics and cannot be told apart: no result can come from that run), or was started for another map,
seed, swarm or controller configuration (caepso_common.joinkey), which would change the run silently.
"""
from typing import NamedTuple, Optional

from caepso_common import joinkey


class Refusal(NamedTuple):
    """Why a join is refused: kind is 'claims', 'type', 'duplicate' (the run fails) or 'config'."""
    kind: str
    text: str


def join_refusal(robot_id, join, want_type, world_values, config_key, known_instance,
                 second_robot_possible, scenario='') -> Optional[Refusal]:
    """The Refusal of this join (a caepso_msgs/Join, or anything with its fields) on
    /robot_<robot_id>/join, or None to let it in.

    want_type: the type the world gives robot_id; world_values: joinkey.world_values of the run;
    config_key: the run's robot_config_key ('': not checked); known_instance: the instance robot_id
    joined with before (None); second_robot_possible: whether a new instance would be a second robot
    rather than a restart (the run is under way and robot_id is not lost, or two writers are on the
    join topic); scenario: named in the type refusal."""
    if join.robot_id != robot_id:
        return Refusal('claims', f'join on /robot_{robot_id}/join claims robot_id {join.robot_id}: dropped')
    if join.robot_type >= 0 and join.robot_type != want_type:
        return Refusal('type', f'robot {robot_id} declares robot_type {join.robot_type}, but the world gives it '
                               f'type {want_type} (scenario {scenario}, robot_types): join refused; start it with '
                               f'robot_type -1 or {want_type}')
    if join.instance and known_instance and join.instance != known_instance and second_robot_possible:
        return Refusal('duplicate', f'two robots joined as robot {robot_id} (instances {known_instance} and '
                                    f'{join.instance[:80]}): the second is refused, and the run cannot tell '
                                    f'their commands apart')
    why = joinkey.mismatch(join.parameters, world_values)
    if why is None and config_key and join.config_key != config_key:
        why = (f'config key {join.config_key[:12] or "(none)"}... is not the run\'s '
               f'{config_key[:12]}... (other controller parameters or knowledge)')
    if why:
        return Refusal('config', f'robot {robot_id} join refused: {why}')
    return None
