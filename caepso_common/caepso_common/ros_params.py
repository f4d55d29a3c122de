"""Declaring a frozen dataclass's fields as ROS parameters, with descriptors, and reading them back.

Shared by the world and robot nodes: each field becomes a read-only parameter whose description is
the field's own (fielddoc.doc), so `ros2 param describe` explains it; the value read back goes through
the dataclass's own validate(), which names the parameter that is wrong in one line.
"""
from dataclasses import MISSING, fields

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterUninitializedException

from .fielddoc import doc_of

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def _is_float_tuple(f):
    return 'float' in str(f.type)


def _ros_type(f, default):
    if isinstance(default, tuple):
        return ParameterType.PARAMETER_DOUBLE_ARRAY if _is_float_tuple(f) else ParameterType.PARAMETER_INTEGER_ARRAY
    return _TYPES[type(default)]


def declare_dataclass(node, cls, prefix='', skip=()):
    """Declare one parameter per field of cls (defaults and descriptions from cls's fields).

    Returns the field names."""
    names = []
    for f in fields(cls):
        if f.name in skip:
            continue
        default = f.default if f.default is not MISSING else f.default_factory()
        name = prefix + f.name
        if isinstance(default, tuple) and not default:
            # An empty list has no ROS type, and a parameter declared by type only has no value:
            # `ros2 param dump` leaves it out, `ros2 param get` says "not set". Declared with the
            # value [] and dynamic typing it is listed, and a given list of numbers is read back
            # (read_dataclass checks the element type).
            kind = 'doubles' if _is_float_tuple(f) else 'integers'
            node.declare_parameter(name, [], ParameterDescriptor(
                description=(doc_of(f) or f.name) + f' (a list of {kind}; [] when not given)',
                dynamic_typing=True, read_only=True))
        else:
            node.declare_parameter(name, default, ParameterDescriptor(
                description=(doc_of(f) or f.name), type=_ros_type(f, default), read_only=True))
        names.append(f.name)
    return names


def _array(name, value, floats):
    """A tuple parameter's value (dynamically typed: any list) as a tuple of float or int."""
    if value is None:
        return ()
    items = list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'typecode') else None
    if items is None or not all((isinstance(v, int) and not isinstance(v, bool)) or (floats and isinstance(v, float))
                                for v in items):
        raise ValueError(f'invalid parameter {name}={value!r}: must be a list of '
                         f'{"numbers" if floats else "integers"}')
    return tuple(float(v) if floats else int(v) for v in items)


def read_dataclass(node, cls, names, prefix='', **overrides):
    """Build cls from the node's parameters; raises ValueError naming a parameter of a wrong type."""
    values = {}
    for name in names:
        try:
            value = node.get_parameter(prefix + name).value
        except ParameterUninitializedException:
            value = None   # an array parameter declared by type only and never set
        f = next(f for f in fields(cls) if f.name == name)
        default = f.default
        if isinstance(default, tuple):
            value = _array(prefix + name, value, _is_float_tuple(f))
        elif isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[name] = value
    values.update(overrides)
    return cls(**values).validate()
