"""The ablation switches of ControllerParams really remove their heuristic (and only when off).

The report's "CAEPSO minus one heuristic" rows are only meaningful if each switch does what it
says; these tests drive real controllers in the real swarm step (the in-process engine's own).
"""
from world_sim.core.config import WorldConfig
from world_sim.core.peer_gate import PeerAdmission
from world_sim.core.swarm_step import SwarmStep
from caepso_common.protocol import HELP_REQUEST, Help
from launch_scripts.engines.inprocess import answer_step, make_swarm
from launch_scripts.swarm import SwarmSpec


def drive(controller_name, steps, world_cfg, **overrides):
    """Run a swarm of one controller for `steps` (the in-process engine's step, radio included);
    return (controllers, every message they sent)."""
    spec = SwarmSpec(world=world_cfg, controller=controller_name, robot_overrides=tuple(overrides.items()))
    world, radio, ctrls = make_swarm(spec)
    swarm = SwarmStep(world, radio)
    admission = PeerAdmission(world_cfg.robots, world_cfg.size, world_cfg.grid)
    sent = []

    def recording(ctrl):
        def decide(obs, inbox):
            cmd = ctrl.step(obs, inbox)
            sent.extend(cmd.outbox)
            return cmd
        return decide

    steppers = {i: recording(c) for i, c in ctrls.items()}
    for _ in range(steps):
        assert answer_step(swarm, steppers, admission.admit) is None
        swarm.close()
        if world.done:
            break
    return ctrls, sent


def test_leave_force_switch():
    cfg = WorldConfig(seed=3)
    on, _ = drive('caepso', 400, cfg)
    off, _ = drive('caepso', 400, cfg, leave_force=False)
    assert sum(c.leave_forces for c in on.values()) > 0
    assert sum(c.leave_forces for c in off.values()) == 0


def test_speculation_switch():
    # with random noise, perceived credits fall below the initial map and speculation lowers cells
    cfg = WorldConfig(seed=3, noise='random')
    flags_on = [c.mask()[1] for c in drive('caepso', 300, cfg)[0].values()]
    flags_off = [c.mask()[1] for c in drive('caepso', 300, cfg, speculation=False)[0].values()]
    SELF_SPECULATION = 2
    assert sum(int((f == SELF_SPECULATION).sum()) for f in flags_on) > \
        sum(int((f == SELF_SPECULATION).sum()) for f in flags_off)


def test_help_switch():
    # heterogeneous: robots meet survivors of the other type and ask for help, unless switched off
    cfg = WorldConfig(seed=5, scenario='heterogeneous', noise='none')
    _, sent_on = drive('caepso', 3000, cfg)
    _, sent_off = drive('caepso', 3000, cfg, help_enabled=False)
    requests = lambda sent: [m for m in sent if isinstance(m, Help) and m.kind == HELP_REQUEST]  # noqa: E731
    assert requests(sent_on)
    assert not requests(sent_off)
