"""One source for a parameter's documentation: the dataclass field that holds it.

    size: int = doc(500, 'Map side in px, 1 px = 1 m [P 500].', low=1)

is the field `size` with default 500, whose text the nodes give as the ROS parameter's description
(`ros2 param describe`), so WorldConfig and ControllerParams document each parameter once, where
it is defined, instead of in a dict in each node beside them. low/high, when given, are the
inclusive bounds a value must lie in: the nodes put them in the descriptor (a FloatingPointRange or
IntegerRange, shown by `ros2 param describe` and enforced by rclpy); a bound that is exclusive
("> 0") stays the dataclass's validate() to enforce, the range then says the closest inclusive
one. Pure: no rclpy.
"""
from dataclasses import field


def doc(default, text, low=None, high=None):
    """A dataclass field with this default and this description, and the range [low, high] when
    either is given (None: unbounded on that side)."""
    metadata = {'doc': text}
    if low is not None or high is not None:
        metadata['range'] = (low, high)
    return field(default=default, metadata=metadata)


def doc_of(f):
    """The description of a dataclass field (dataclasses.Field), or None."""
    return f.metadata.get('doc')


def range_of(f):
    """(low, high) of a dataclass field (either may be None: unbounded), or None when it has none."""
    return f.metadata.get('range')
