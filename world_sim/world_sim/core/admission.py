"""Whether the world lets a robot's join in, pure (no ROS): the rules, in the order checked.

A join is refused when it claims another robot's id than its topic's, declares a robot type the
world does not give that id (the scenario decides what each robot can rescue), was started for
another map, swarm or controller configuration (caepso_common.joinkey), which would change the run
silently, or comes from a second live robot with the id of one the world runs with (the two would
answer the same observations on the same topics). None of these ends the run: the refused robot is
told (/world/status `refused`) and exits; the run goes on with the robots it has. A new instance
whose predecessor left or is gone is no conflict: it is a restart, and takes its place.
"""
from typing import NamedTuple, Optional

from caepso_common import joinkey


class Refusal(NamedTuple):
    """Why a join is refused: kind is 'claims', 'type', 'config' or 'duplicate'; text one line."""
    kind: str
    text: str


def join_refusal(robot_id, join, want_type, world_values, config_key, conflict, scenario='') -> Optional[Refusal]:
    """The Refusal of this join (a caepso_msgs/Join, or anything with its fields) on
    /robot_<robot_id>/join, or None to let it in.

    want_type: the type the world gives robot_id; world_values: joinkey.world_values of the run;
    config_key: the run's robot_config_key ('': not checked); conflict: the instance robot_id runs
    with is another one and still alive (this join is a second robot, not a restart); scenario:
    named in the type refusal. The configuration is checked before the conflict: a misconfigured
    newcomer is told what is wrong with it, whatever else is."""
    if join.robot_id != robot_id:
        return Refusal('claims', f'join on /robot_{robot_id}/join claims robot_id {join.robot_id}: dropped')
    if join.robot_type >= 0 and join.robot_type != want_type:
        return Refusal('type', f'robot {robot_id} declares robot_type {join.robot_type}, but the world gives it '
                               f'type {want_type} (scenario {scenario}, robot_types): join refused; start it with '
                               f'robot_type -1 or {want_type}')
    why = joinkey.mismatch(join.parameters, world_values)
    if why is None and config_key and join.config_key != config_key:
        why = (f'config key {join.config_key[:12] or "(none)"}... is not the run\'s '
               f'{config_key[:12]}... (other controller parameters or knowledge)')
    if why:
        return Refusal('config', f'robot {robot_id} join refused: {why}')
    if conflict:
        return Refusal('duplicate', f'join refused: a second live robot {robot_id} (instance {join.instance[:80]}); '
                                    f'the world runs with the one already joined, and the run goes on')
    return None
