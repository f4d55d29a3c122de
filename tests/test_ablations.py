"""The ablation switches of ControllerParams really remove their heuristic (and only when off).

The report's "CAEPSO minus one heuristic" rows are only meaningful if each switch does what it
says; these tests drive real controllers against the real world model.
"""
from dataclasses import replace

from world_sim.config import WorldConfig
from caepso_common.protocol import HELP_REQUEST, Help
from world_sim.world import World

from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import make_controller


def drive(controller_name, steps, world_cfg, **overrides):
    """Run every robot of a world with one controller for `steps` (no radio); return (ctrls, outboxes)."""
    world = World(world_cfg)
    params = replace(ControllerParams(swarm_size=world_cfg.robots), **overrides)
    ctrls = {i: make_controller(controller_name, i, params, world_cfg.seed) for i in world.robot_ids}
    sent = []
    for _ in range(steps):
        cmds = {}
        for i in world.robot_ids:
            cmds[i] = ctrls[i].step(world.observe(i), [])
            sent.extend(cmds[i].outbox)
        world.apply(cmds)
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
