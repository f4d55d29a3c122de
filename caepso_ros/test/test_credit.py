"""Credit assignment (SPEC 4.2 c): +10 rescue, +1 positive area, -1 idle after t_idle, -5 collision."""
import pytest

from caepso_ros.core.credit import CreditAssignment
from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import make_controller

from sim_helpers import obs, survivor, window

P = ControllerParams()


def test_rescue_and_positive_area_rewards():
    c = CreditAssignment(P)
    assert c.update(n_rescued=2, positive=True, found=True, collided=False) == pytest.approx(21.0)
    assert c.update(n_rescued=0, positive=True, found=False, collided=False) == pytest.approx(1.0)
    assert c.update(n_rescued=0, positive=False, found=False, collided=False) == pytest.approx(0.0)
    assert c.total_reward == pytest.approx(22.0) and c.total_punishment == 0.0


def test_collision_punishment():
    c = CreditAssignment(P)
    assert c.update(0, False, True, collided=True) == pytest.approx(-5.0)
    assert c.total_punishment == pytest.approx(5.0) and c.total_reward == 0.0


def test_idle_punishment_starts_exactly_at_t_idle_idle_steps():
    c = CreditAssignment(P)
    rewards = [c.update(0, False, False, False) for _ in range(P.t_idle + 2)]
    assert rewards[:P.t_idle - 1] == [0.0] * (P.t_idle - 1)   # idle steps 1..99: free
    assert rewards[P.t_idle - 1] == -1.0                       # the 100th idle step: punished
    assert rewards[P.t_idle:] == [-1.0, -1.0]
    assert c.total_punishment == pytest.approx(3.0)


def test_positive_area_reward_does_not_reset_idle_but_a_find_does():
    c = CreditAssignment(P)
    for _ in range(P.t_idle - 1):
        assert c.update(0, True, False, False) == 1.0        # rewarded, but still idle
    assert c.update(0, True, False, False) == 0.0            # +1 - 1
    c.update(0, True, True, False)                           # a detection: idle reset
    assert c.idle == 0
    assert c.update(0, False, False, False) == 0.0
    c2 = CreditAssignment(P)
    for _ in range(150):
        c2.update(0, False, False, False)
    c2.update(1, False, False, False)                        # a rescue resets too
    assert c2.idle == 0


def test_expertness_ratio():
    c = CreditAssignment(P)
    assert c.ratio() == 0.0
    c.update(1, True, True, True)     # R = 11, P = 5
    assert c.ratio() == pytest.approx(6.0 / 17.0)


@pytest.mark.parametrize('name', ['random', 'linear', 'pso', 'aepso', 'caepso'])
def test_controllers_report_reward_totals_in_their_commands(name):
    ctrl = make_controller(name, 0, P, 3)
    credit = window(2.0)
    total_r = total_p = 0.0
    for t in range(P.t_idle + 5):
        o = obs(t, 250.5, 250.5, credit=credit, rescued=(7,) if t == 1 else (),
                collided=(t == 2))
        cmd = ctrl.step(o, [])
        assert cmd.total_reward >= 0 and cmd.total_punishment >= 0
        assert cmd.total_reward - cmd.total_punishment == pytest.approx(total_r - total_p + cmd.reward)
        total_r, total_p = cmd.total_reward, cmd.total_punishment
    assert total_r >= 10 + (P.t_idle + 5)          # one rescue, positive area every step
    assert total_p >= 5                            # one collision


def test_a_survivor_of_another_type_does_not_reset_idle():
    ctrl = make_controller('aepso', 0, P, 3)
    other = survivor(1, 252.0, 250.5, type=1)
    for t in range(P.t_idle):
        ctrl.step(obs(t, 250.5, 250.5, robot_type=0, credit=window(1.0), detections=(other,)), [])
    assert ctrl.credit.idle == P.t_idle
    mine = survivor(2, 252.0, 250.5, type=0)
    ctrl.step(obs(P.t_idle, 250.5, 250.5, robot_type=0, credit=window(1.0), detections=(mine,)), [])
    assert ctrl.credit.idle == 0
