"""The in-process engine: the world, the radio and every robot's controller in one Python process.

It drives the swarm step the world node drives (world_sim.core.swarm_step: same model, barrier, radio
rule and recording) with the same controllers and the same admission of peer messages, every answer at
once and without DDS, so a batch of runs is fast and its results equal those of the `ros` engine
for the same seed.
"""
import time

from caepso_common import rng
from world_sim.core.peer_gate import PeerAdmission
from world_sim.core.radio import Radio
from world_sim.core.swarm_step import SwarmStep
from world_sim.core.world import World

from caepso_ros.knowledge_io import load_knowledge
from caepso_ros.core.registry import make_controller


class SetupInterrupted(KeyboardInterrupt):
    """should_stop() said stop while the swarm was being set up: there is no run to write."""


def controller_failure(robot_id, step, exc):
    """The one line that says a robot's controller failed (summary 'failure', CLI message)."""
    text = ' '.join(str(exc).split())[:200]
    return f'robot {robot_id} at step {step}: controller failed ({type(exc).__name__}: {text})'


def make_swarm(spec, knowledge=None, should_stop=None):
    """World, radio and controllers of a run (knowledge: a PastKnowledge, else spec's file).
    should_stop() is asked after every controller built (a big swarm takes a while)."""
    spec.validate()
    world = World(spec.world)
    if should_stop is not None and should_stop():
        raise SetupInterrupted()
    radio = Radio(spec.world)
    if knowledge is None and spec.knowledge_file and spec.controller == 'caepso':
        knowledge = load_knowledge(spec.knowledge_file)
    params = spec.controller_params()
    controllers = {}
    for i in world.robot_ids:
        if should_stop is not None and should_stop():
            raise SetupInterrupted()
        # the seed a ROS robot is handed in its observations: never the run seed (SPEC 2.6)
        controllers[i] = make_controller(spec.controller, i, params, rng.robot_seed(spec.world.seed, i),
                                         knowledge=knowledge)
    return world, radio, controllers


def answer_step(swarm, steppers, admit):
    """Every robot answers the step under way of swarm (a SwarmStep): its observation and inbox to
    its controller's step (steppers: {robot id: controller.step}), the command and the outbox
    messages admit lets in (the radio's rule, PeerAdmission.admit) to the swarm step. Returns None,
    or (robot id, step, exception) of a controller that raised (the step is then not answered)."""
    step = swarm.step
    deliveries = swarm.deliveries()
    # the world's own observe (SwarmStep.observe only passes it on): one call less per robot-step
    observe, add_command, add_outbox, radio = swarm.world.observe, swarm.add_command, swarm.add_outbox, swarm.radio
    for i, decide in steppers.items():
        inbox = deliveries.get(i, [])
        try:
            cmd = decide(observe(i, len(inbox)), inbox)
        except Exception as e:   # a bug, or an input the checks let through: no result
            return i, step, e
        routed = 0
        for message in cmd.outbox:
            # the same admission as the ROS radio: a refused message is counted and not routed
            refused = admit(i, message)
            if refused is None:
                routed += add_outbox(i, message) == 'taken'   # a repeated seq: the first stands
            else:
                radio.reject(refused.kind)
        # the count of what reached the barrier: a refused message is not waited for (the ROS
        # robot announces what it sent, and a refused one leaves it late: not an honest robot)
        add_command(i, cmd, routed)
    return None


def run_inprocess(spec, knowledge=None, out_dir=None, progress=None, should_stop=None):
    """Run one mission; returns (its summary dict, the recorder), and writes out_dir if given.

    progress(step, world) is called every 1000 steps; should_stop() ends the run early
    (Ctrl-C handling of the CLI), in which case the summary says ended='interrupted'; during the
    set-up it is asked after every robot, and a set-up it stops raises SetupInterrupted.

    A controller that raises ends the run at that step with ended='failed' and a one-line
    `failure` (robot, step, exception) in the summary: a run in which a robot could not decide is
    no result (the batch and the CLI refuse it), whatever the other robots did.
    """
    world, radio, controllers = make_swarm(spec, knowledge, should_stop)
    swarm = SwarmStep(world, radio)
    robots = spec.world.robots
    admission = PeerAdmission(robots, spec.world.size, spec.world.grid)
    t0 = time.perf_counter()
    ended = 'done'
    failure = None
    steppers = {i: controllers[i].step for i in world.robot_ids}
    while not world.done:
        failed = answer_step(swarm, steppers, admission.admit)
        if failed is not None:
            failure = controller_failure(*failed)
            ended = 'failed'
            break
        swarm.close()
        if progress is not None and world.step % 1000 == 0:
            progress(world.step, world)
        if should_stop is not None and should_stop():
            ended = 'interrupted'
            break
    wall = time.perf_counter() - t0
    extra = dict(engine='inprocess', controller=spec.controller, noise=spec.world.noise,
                 scenario=spec.world.scenario, seed=spec.world.seed, robots=robots,
                 knowledge=bool(knowledge) or bool(spec.knowledge_file and spec.controller == 'caepso'),
                 ended=ended, wall_s=round(wall, 3), **({'failure': failure} if failure else {}),
                 steps_per_s=round(world.step / wall, 1) if wall > 0 else 0.0,
                 radio=dict(radio.counters))
    recorder = swarm.recorder
    if out_dir:
        return recorder.write(out_dir, **extra), recorder
    return recorder.summary(**extra), recorder
