"""Declaring a frozen dataclass's fields as ROS parameters, with descriptors, and reading them back.

Shared by every node: each field becomes a read-only parameter whose description is the field's
own (fielddoc.doc) and whose range, when the field has one, is a FloatingPointRange or IntegerRange,
so `ros2 param describe` explains it and shows its bounds; the value read back goes through the
dataclass's own validate(), which names the parameter that is wrong in one line. An integer given
for a double parameter (`-p comm_range:=100`) is taken as that number: YAML reads `100` as an
integer, and refusing it would only teach the user to type `100.0`.

Undeclared parameters: rclpy keeps every override given to a node (the command line's -p, the
sections of a params file that match the node) and silently ignores those no one declares, so a
typo ran with the default. refuse_undeclared names such a parameter in one line (with the closest
declared name), which the executables turn into exit 2. The rule, per source of the override:
  -p name:=value, and a params file section whose last name is the node's (/world, /**/robot,
  /robot_0/robot): the name must be declared by a node of this process, as those are written for it;
  a section whose node name is a wildcard (/**, /robot_0/*): the name may belong to any node of
  the swarm, as such a section is shared by all of them, so one no node here declares is left out
  (said at debug level), never refused.
"""
import difflib
import math
import sys
from dataclasses import MISSING, fields

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterValueException, ParameterUninitializedException
from rclpy.parameter import Parameter

from .fielddoc import doc_of, range_of

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
INT64_MAX = 2 ** 63 - 1
# parameters some node in this process declares besides the node checked (the `robots` executable's
# host node and its robot nodes read the same command line): note_declared adds to it
_DECLARED_IN_PROCESS = set()
_ARGV = []   # the command line rclpy.init read (remember_argv); sys.argv when never told


def _is_float_tuple(f):
    return 'float' in str(f.type)


def _ros_type(f, default):
    if isinstance(default, tuple):
        return ParameterType.PARAMETER_DOUBLE_ARRAY if _is_float_tuple(f) else ParameterType.PARAMETER_INTEGER_ARRAY
    return _TYPES[type(default)]


def _ranged(descriptor, f, default):
    """descriptor with the field's range (fielddoc.doc low/high), for an int or float field."""
    bounds = range_of(f)
    if bounds is None or isinstance(default, (bool, tuple, str)):
        return descriptor
    low, high = bounds
    if isinstance(default, float):
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(-math.inf if low is None else low), to_value=float(math.inf if high is None else high),
            step=0.0)]
    else:
        descriptor.integer_range = [IntegerRange(
            from_value=int(-INT64_MAX - 1 if low is None else low), to_value=int(INT64_MAX if high is None else high),
            step=0)]
    return descriptor


def _integer_as_double(node, name):
    """An integer override of a double parameter as that double (rclpy would refuse its type)."""
    given = node._parameter_overrides.get(name)
    if given is not None and given.type_ == Parameter.Type.INTEGER:
        node._parameter_overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(given.value))


def declare_dataclass(node, cls, prefix='', skip=()):
    """Declare one parameter per field of cls (defaults, descriptions and ranges from cls's fields).

    Returns the field names; a given value out of a field's range raises ValueError (one line)."""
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
            if isinstance(default, float):
                _integer_as_double(node, name)
            descriptor = _ranged(ParameterDescriptor(description=(doc_of(f) or f.name), type=_ros_type(f, default),
                                                     read_only=True), f, default)
            try:
                node.declare_parameter(name, default, descriptor)
            except InvalidParameterValueException:
                given = node._parameter_overrides.get(name)
                low, high = range_of(f)
                raise ValueError(f'invalid parameter {name}={given.value if given else default!r}: must be in '
                                 f'[{"-inf" if low is None else low}, {"inf" if high is None else high}]') from None
        names.append(f.name)
    return names


def make_use_sim_time_read_only(node):
    """Declare use_sim_time again, read-only and with its current value: rclpy declares it
    writable, while every other parameter of these nodes is fixed once the node runs (the protocol
    runs on steady time; use_sim_time only says whether the stamps' clock follows /clock)."""
    value = node.get_parameter('use_sim_time').value
    node.undeclare_parameter('use_sim_time')
    node.declare_parameter('use_sim_time', bool(value), ParameterDescriptor(
        description='Whether this node\'s ROS clock follows /clock (the world publishes it); set at start-up '
                    'only: the protocol runs on steady time either way.',
        type=ParameterType.PARAMETER_BOOL, read_only=True))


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


# ---- undeclared parameters ------------------------------------------------------------------------

def remember_argv(argv):
    """The command line this process gave rclpy.init (entry.init_or_exit tells it here)."""
    _ARGV[:] = list(sys.argv if argv is None else argv)


def note_declared(names):
    """Names another node of this process declares (or will): not refused by refuse_undeclared."""
    _DECLARED_IN_PROCESS.update(names)


def _fqn(node):
    ns = node.get_namespace().rstrip('/')
    return f'{ns}/{node.get_name()}'


def _section_matches(key, fqn):
    """Whether a params file's node section key applies to the node fqn, as rcl reads it (names
    separated by '/', a wildcard a whole name: * one name, ** any number)."""
    tokens = [t for t in str(key).strip('/').split('/') if t]
    parts = [p for p in fqn.strip('/').split('/') if p]

    def match(i, j):
        if i == len(tokens):
            return j == len(parts)
        if tokens[i] == '**':
            return any(match(i + 1, k) for k in range(j, len(parts) + 1))
        return j < len(parts) and tokens[i] in ('*', parts[j]) and match(i + 1, j + 1)
    return match(0, 0)


def _ros_arg_sources(argv):
    """(names given with -p, params files) of the --ros-args parts of argv."""
    names, files, inside = set(), [], False
    argv = list(argv or ())
    for i, arg in enumerate(argv):
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside and arg in ('-p', '--param') and i + 1 < len(argv):
            rule = argv[i + 1].split(':=', 1)[0]
            names.add(rule.rsplit(':', 1)[-1])   # node:name:=value names a parameter of node
        elif inside and arg == '--params-file' and i + 1 < len(argv):
            files.append(argv[i + 1])
    return names, files


def _shared_only(fqn, argv):
    """Names that reach the node fqn only from params file sections whose node name is a wildcard."""
    given, files = _ros_arg_sources(argv)
    shared, own = set(), set(given)
    for path in files:
        try:
            with open(path) as f:
                doc = yaml.safe_load(f) or {}
        except (OSError, yaml.YAMLError):
            continue   # rcl read it already (or refused it): nothing more to learn here
        for key, body in (doc.items() if isinstance(doc, dict) else ()):
            if not isinstance(body, dict) or not _section_matches(key, fqn):
                continue
            params = body.get('ros__parameters') or {}
            last = str(key).strip('/').split('/')[-1]
            (shared if last in ('*', '**') else own).update(_flat_names(params))
    return shared - own


def _flat_names(params, prefix=''):
    """Parameter names of a ros__parameters mapping (nested mappings are dotted names)."""
    out = set()
    for k, v in (params.items() if isinstance(params, dict) else ()):
        if isinstance(v, dict):
            out |= _flat_names(v, f'{prefix}{k}.')
        else:
            out.add(f'{prefix}{k}')
    return out


def undeclared(node, argv=None, declared=()):
    """Sorted names given to node (its overrides) that no node of the process declares, except
    those only a wildcard section of a params file gives (the module docstring says why)."""
    known = set(node._parameters) | _DECLARED_IN_PROCESS | set(declared)
    extra = set(node._parameter_overrides) - known
    if not extra:
        return []
    shared = _shared_only(_fqn(node), argv if argv is not None else (_ARGV or sys.argv))
    left = extra & shared
    if left:
        node.get_logger().debug(f'parameters of a wildcard section not used by this node: {", ".join(sorted(left))}')
    return sorted(extra - shared)


def refuse_undeclared(node, argv=None, declared=()):
    """ValueError (one line) naming the first undeclared parameter given to node, with a "did you
    mean" when a declared name is close; argv: the process's command line (remember_argv's when None)."""
    bad = undeclared(node, argv, declared)
    if not bad:
        return
    known = sorted(set(node._parameters) | _DECLARED_IN_PROCESS | set(declared))
    close = difflib.get_close_matches(bad[0], known, n=1)
    hint = f' (did you mean {close[0]}?)' if close else ''
    more = f' (and {", ".join(bad[1:])})' if len(bad) > 1 else ''
    raise ValueError(f'unknown parameter {bad[0]}{hint}{more}: {_fqn(node)} has no such parameter '
                     f'(config/swarm.yaml lists every parameter of the swarm)')


def seal(node, argv=None, declared=()):
    """Once node declared its parameters: use_sim_time read-only like them, and a parameter given
    to it that nothing declares refused (ValueError, one line: refuse_undeclared)."""
    make_use_sim_time_read_only(node)
    refuse_undeclared(node, argv, declared)
