"""A mission of a world that stays up, pure (no rclpy): what a RunMission goal asks for, as the
WorldConfig of its run, and the action's result from the run's summary.

The world node's one-shot run and a mission build their world the same way, World(config): a
mission's config is the graph's with the goal's seed, max_steps, scenario and noise, so that the
mission is the run `caepso run --engine inprocess` makes of the same settings. The geometry and the
swarm stay the graph's (the robots joined for them), and so do the robots' controller and knowledge
file: a robot process builds its controller from its own parameters, so a goal that names others is
refused with the reason, not run with robots that would not follow it.
"""
import json
import os
from dataclasses import replace


def mission_config(base, seed=-1, max_steps=0, scenario='', noise=''):
    """The WorldConfig of a goal's mission over the graph's config base; a negative seed, 0 steps or
    '' keeps base's value. ValueError (one line naming the goal field) for a value the world refuses."""
    changes = {}
    if seed >= 0:
        changes['seed'] = int(seed)
    if max_steps < 0:
        raise ValueError(f'invalid goal max_steps={max_steps}: must be >= 1 (0: the graph\'s {base.max_steps})')
    if max_steps:
        changes['max_steps'] = int(max_steps)
    if scenario:
        changes['scenario'] = scenario
    if noise:
        changes['noise'] = noise
    config = replace(base, **changes)
    try:
        config.validate()
    except ValueError as e:
        raise ValueError(str(e).replace('invalid parameter', 'invalid goal', 1)) from None
    return config


def goal_refusal(goal, joined, base):
    """None if the robots can run this goal's mission, else why not (one line). joined: robot id ->
    the controller it joined with; base: the graph's WorldConfig."""
    controllers = sorted(set(joined.values()))
    if goal.controller and controllers != [goal.controller]:
        return (f'goal controller {goal.controller!r}: the robots run {", ".join(controllers) or "nothing yet"} '
                f'(a robot builds its controller from its own parameters: launch the graph with '
                f'controller:={goal.controller})')
    if goal.knowledge_file:
        return (f'goal knowledge_file {goal.knowledge_file!r}: a robot loads its knowledge file when it starts '
                f'(launch the graph with knowledge_file:=...)')
    if 'oracle' in controllers and ((goal.noise and goal.noise != base.noise)
                                    or (goal.scenario and goal.scenario != base.scenario)):
        return ('goal noise / scenario: the oracle robots were started with the graph\'s noise model and '
                'scenario (launch the graph with them)')
    return None


def mission_dir(output_dir, number):
    """Where mission `number` (1, 2, ...) writes its files: output_dir/mission-<number>; '' for none."""
    return os.path.join(output_dir, f'mission-{number}') if output_dir else ''


def result_fields(summary, output_dir):
    """The RunMission result's fields (a dict) of a run's summary (RunRecorder.summary)."""
    return dict(ended=str(summary.get('ended', '')), survivors=int(summary['survivors']),
                rescued=int(summary['rescued']), eliminated=int(summary['eliminated']),
                steps=int(summary['steps_run']), mapped_percent=100.0 * float(summary['mapped_fraction']),
                failure=str(summary.get('failure', '')), output_dir=output_dir,
                summary_json=json.dumps(summary, sort_keys=True, default=str))
