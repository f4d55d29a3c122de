"""The in-process engine: the world, the radio and every robot's controller in one Python process.

It runs the lockstep protocol of docs/DESIGN.md exactly as the distributed system does (same
model, same controllers, same radio rule, same validation, same inbox order), without DDS, so a
batch of runs is fast and its results equal those of the `ros` engine for the same seed.
"""
import time

from world_sim import validation
from world_sim.radio import Radio
from world_sim.recorder import RunRecorder
from world_sim.world import World

from caepso_ros.core.knowledge import load_knowledge
from caepso_ros.core.registry import make_controller


def make_swarm(spec, knowledge=None):
    """World, radio and controllers of a run (knowledge: a PastKnowledge, else spec's file)."""
    spec.validate()
    world = World(spec.world)
    radio = Radio(spec.world)
    if knowledge is None and spec.knowledge_file and spec.controller == 'caepso':
        knowledge = load_knowledge(spec.knowledge_file)
    params = spec.controller_params()
    controllers = {i: make_controller(spec.controller, i, params, spec.world.seed, knowledge=knowledge)
                   for i in world.robot_ids}
    return world, radio, controllers


def run_inprocess(spec, knowledge=None, out_dir=None, progress=None, should_stop=None):
    """Run one mission; returns its summary dict (and writes out_dir if given).

    progress(step, world) is called every 1000 steps; should_stop() ends the run early
    (Ctrl-C handling of the CLI), in which case the summary says ended='interrupted'.
    """
    world, radio, controllers = make_swarm(spec, knowledge)
    recorder = RunRecorder(world)
    robots = spec.world.robots
    t0 = time.perf_counter()
    ended = 'done'
    while not world.done:
        step = world.step
        deliveries = radio.deliveries(step)
        commands, pairs = {}, []
        for i in world.robot_ids:
            inbox = deliveries.get(i, [])
            cmd = controllers[i].step(world.observe(i, len(inbox)), inbox)
            commands[i] = cmd
            for message in cmd.outbox:
                # the same gate as the ROS radio: an invalid message is counted and not routed
                if validation.check_peer(message, robots) is None and message.sender_id == i:
                    pairs.append((i, message))
                else:
                    radio.reject('malformed' if message.sender_id == i else 'spoofed')
        radio_events = radio.route(step, pairs, world.positions()) or []
        events = list(world.apply(commands)) + list(radio_events)
        recorder.add_step(events)
        if progress is not None and world.step % 1000 == 0:
            progress(world.step, world)
        if should_stop is not None and should_stop():
            ended = 'interrupted'
            break
    wall = time.perf_counter() - t0
    extra = dict(engine='inprocess', controller=spec.controller, noise=spec.world.noise,
                 scenario=spec.world.scenario, seed=spec.world.seed, robots=robots,
                 knowledge=bool(knowledge) or bool(spec.knowledge_file and spec.controller == 'caepso'),
                 ended=ended, wall_s=round(wall, 3),
                 steps_per_s=round(world.step / wall, 1) if wall > 0 else 0.0,
                 radio=dict(radio.counters))
    if out_dir:
        return recorder.write(out_dir, **extra), recorder
    return recorder.summary(**extra), recorder
