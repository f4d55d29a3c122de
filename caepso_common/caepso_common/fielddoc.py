"""One source for a parameter's documentation: the dataclass field that holds it.

    size: int = doc(500, 'Map side in px, 1 px = 1 m [P 500].')

is the field `size` with default 500, whose text the nodes give as the ROS parameter's description
(`ros2 param describe`), so WorldConfig and ControllerParams document each parameter once, where
it is defined, instead of in a dict in each node beside them. Pure: no rclpy.
"""
from dataclasses import field


def doc(default, text):
    """A dataclass field with this default and this description."""
    return field(default=default, metadata={'doc': text})


def doc_of(f):
    """The description of a dataclass field (dataclasses.Field), or None."""
    return f.metadata.get('doc')
