"""make_controller(name, robot_id, params, seed, knowledge=None), the table of controllers, and what
each is given of the world (given_of_world)."""
from .aepso import AEPSOController
from .baselines import LinearController, RandomController
from .caepso import CAEPSOController
from .oracle import OracleController
from .params import ControllerParams
from .pso import PSOController

CONTROLLERS = {
    'random': RandomController,
    'linear': LinearController,
    'pso': PSOController,
    'aepso': AEPSOController,
    'caepso': CAEPSOController,
    'oracle': OracleController,
}


def make_controller(name, robot_id, params=None, seed=0, knowledge=None):
    """A new controller. name: one of CONTROLLERS; params: ControllerParams (defaults if None);
    knowledge: a PastKnowledge (used by caepso when params.use_knowledge)."""
    cls = CONTROLLERS.get(name)
    if cls is None:
        raise ValueError(f'invalid controller {name!r}: must be one of {", ".join(CONTROLLERS)}')
    if params is None:
        params = ControllerParams()
    return cls(robot_id, params, seed, knowledge)


def given_of_world(name, world):
    """The ControllerParams values controller `name` takes from the world's configuration (a
    WorldConfig) beyond the geometry every robot shares: its class's given_of_world(world), {} for
    a controller that has none (every one but the oracle: SPEC 4.7) or an unknown name."""
    given = getattr(CONTROLLERS.get(name), 'given_of_world', None)
    return given(world) if given is not None else {}
