"""Every code a .msg defines has one source: the .msg.

Code that may import the generated classes takes the codes from them (conversions.EVENT_KINDS,
summary_from_messages' states and radio counters). The pure cores may not (test_import_graph), so
their plain constants are compared here with the generated ones: a .msg edited without them fails.
"""
import pytest

from caepso_common import conversions, protocol
from caepso_common.conversions import EVENT_KINDS, constant_names, msg_constants
from caepso_msgs import msg as msgs
from launch_scripts import summary_from_messages
from world_sim import visualization
from world_sim.core import placement
from world_sim.core.config import WorldConfig
from world_sim.core.radio import REJECT_REASONS, Radio

# (generated message class, {constant name in the .msg: the pure module's constant})
PURE_CONSTANTS = [
    (msgs.RobotCommand, {'EXPLORE': protocol.EXPLORE, 'EXPLOIT': protocol.EXPLOIT, 'BOUNDARY': protocol.BOUNDARY,
                         'HELP': protocol.HELP, 'SWEEP': protocol.SWEEP}),
    (msgs.Detection, {'SURVIVOR': protocol.SURVIVOR, 'OBSTACLE': protocol.OBSTACLE}),
    (msgs.MaskCell, {'INITIAL': protocol.INITIAL, 'SELF_OBSERVATION': protocol.SELF_OBSERVATION,
                     'SELF_SPECULATION': protocol.SELF_SPECULATION,
                     'NEIGHBOR_OBSERVATION': protocol.NEIGHBOR_OBSERVATION,
                     'NEIGHBOR_SPECULATION': protocol.NEIGHBOR_SPECULATION}),
    (msgs.Help, {'REQUEST': protocol.HELP_REQUEST, 'ACK': protocol.HELP_ACK}),
    (msgs.SurvivorState, {'ALIVE': placement.ALIVE, 'RESCUED': placement.RESCUED, 'ELIMINATED': placement.ELIMINATED}),
]


@pytest.mark.parametrize('msg_class, pure', PURE_CONSTANTS, ids=lambda v: getattr(v, '__name__', ''))
def test_the_pure_constants_are_the_msg_constants(msg_class, pure):
    """Same names, same values, none missing on either side."""
    assert msg_constants(msg_class) == pure


def test_msg_constants_are_the_generated_class_attributes_and_nothing_else():
    constants = msg_constants(msgs.WorldEvent)
    assert constants and all(getattr(msgs.WorldEvent, name) == code for name, code in constants.items())
    assert 'SLOT_TYPES' not in constants and msg_constants(msgs.Observation) == {}


def test_event_kinds_follow_the_world_event_codes():
    for name, code in msg_constants(msgs.WorldEvent).items():
        assert EVENT_KINDS[code] == name.lower()
        event = protocol.Event(step=3, kind=name.lower(), robot_id=1, other_id=2)
        assert conversions.event_to_msg(event).kind == code
        assert conversions.event_from_msg(conversions.event_to_msg(event)) == event


def test_every_event_kind_the_simulator_emits_has_a_code():
    """The kinds the world, the radio and the step write as plain strings are the WorldEvent codes."""
    import ast
    from pathlib import Path
    root = Path(placement.__file__).parent
    emitted = set()
    for source in ('world.py', 'radio.py', 'swarm_step.py'):
        for node in ast.walk(ast.parse((root / source).read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, 'attr', getattr(node.func, 'id', '')) == 'Event':
                kind = node.args[1] if len(node.args) > 1 else next(k.value for k in node.keywords if k.arg == 'kind')
                emitted.add(kind.value)
    assert emitted == set(EVENT_KINDS), emitted ^ set(EVENT_KINDS)   # and every code has a writer


def test_the_summary_takes_states_and_counters_from_the_messages():
    assert summary_from_messages.STATES == ('WAITING', 'RUNNING', 'FINISHED')
    assert [summary_from_messages.STATES[code] for code in msg_constants(msgs.WorldStatus).values()] == \
        list(msg_constants(msgs.WorldStatus))
    radio_fields = set(msgs.RadioStats.get_fields_and_field_types()) - {'header', 'step'}
    assert set(summary_from_messages.RADIO_KEYS) == radio_fields


def test_the_radio_counts_every_radio_stats_field():
    """radio_stats_to_msg reads each RadioStats counter from Radio.counters, and a rejection reason
    is counted under rejected_<reason>: the pure radio's names against the .msg's fields."""
    radio = Radio(WorldConfig(seed=1))
    radio_fields = set(msgs.RadioStats.get_fields_and_field_types()) - {'header', 'step'}
    assert radio_fields <= set(radio.counters)
    assert {'rejected_' + reason for reason in REJECT_REASONS} == {f for f in radio_fields if f.startswith('rejected_')}
    msg = conversions.radio_stats_to_msg(dict(radio.counters, lost=7), step=4, step_ns=100_000_000)
    assert msg.lost == 7 and msg.step == 4


def test_constant_names_refuses_codes_that_are_not_0_1_2():
    class Gapped(type):
        @classmethod
        def __prepare__(cls, name, bases, **kwargs):
            return {'A': 0, 'B': 2}

    class Message(metaclass=Gapped):
        pass
    with pytest.raises(ValueError, match='not 0, 1'):
        constant_names(Message)
    assert constant_names(msgs.SurvivorState) == ('ALIVE', 'RESCUED', 'ELIMINATED')


def test_a_colour_for_every_survivor_state():
    assert len(visualization.SURVIVOR_COLOURS) == len(msg_constants(msgs.SurvivorState))
