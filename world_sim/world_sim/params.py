"""Declaring a frozen dataclass's fields as ROS parameters, with descriptors, and reading them back.

Shared by the world and robot nodes: each field becomes a read-only parameter whose description is
taken from `descriptions`, so `ros2 param describe` explains it; the value read back goes through
the dataclass's own validate(), which names the parameter that is wrong in one line.
"""
from dataclasses import MISSING, fields

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def _is_float_tuple(f):
    return 'float' in str(f.type)


def _ros_type(f, default):
    if isinstance(default, tuple):
        return ParameterType.PARAMETER_DOUBLE_ARRAY if _is_float_tuple(f) else ParameterType.PARAMETER_INTEGER_ARRAY
    return _TYPES[type(default)]


def declare_dataclass(node, cls, descriptions, prefix='', skip=()):
    """Declare one parameter per field of cls (defaults from cls). Returns the field names."""
    names = []
    for f in fields(cls):
        if f.name in skip:
            continue
        default = f.default if f.default is not MISSING else f.default_factory()
        desc = ParameterDescriptor(description=descriptions.get(f.name, f.name),
                                   type=_ros_type(f, default), read_only=True)
        name = prefix + f.name
        if isinstance(default, tuple) and not default:
            node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY if _is_float_tuple(f)
                                   else Parameter.Type.INTEGER_ARRAY, desc)
        else:
            node.declare_parameter(name, default, desc)
        names.append(f.name)
    return names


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
            value = tuple(float(v) if _is_float_tuple(f) else v for v in value) if value is not None else ()
        elif isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[name] = value
    values.update(overrides)
    return cls(**values).validate()
