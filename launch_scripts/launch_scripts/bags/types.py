"""The message types and QoS of a bag: rosbags' Jazzy types plus caepso_msgs, the Python class of
a type name, and the QoS a publisher offers (for metadata.yaml) or a recorder subscribes with."""
import glob
import importlib
import os
from pathlib import Path


def typestore():
    """rosbags' Jazzy types plus every caepso_msgs message, registered from the installed .msg files."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    register_package(store, 'caepso_msgs')
    return store


def register_package(store, package):
    """Register every msg/*.msg of an installed package (share/<package>/msg) in a rosbags store."""
    from ament_index_python.packages import get_package_share_directory
    from rosbags.typesys import get_types_from_msg
    types = {}
    for path in sorted(glob.glob(os.path.join(get_package_share_directory(package), 'msg', '*.msg'))):
        types.update(get_types_from_msg(Path(path).read_text(), f'{package}/msg/{Path(path).stem}'))
    store.register(types)
    return sorted(types)


def message_class(type_name):
    """The Python class of 'pkg/msg/Name' (what rosidl_runtime_py.utilities.get_message does)."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _qos_time(duration):
    ns = duration.nanoseconds
    return ns // 1_000_000_000, ns % 1_000_000_000


def offered_qos(profile):
    """An rclpy QoSProfile (as a publisher offers it) as a rosbags Qos for metadata.yaml."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=QosTime(*_qos_time(profile.deadline)), lifespan=QosTime(*_qos_time(profile.lifespan)),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=QosTime(*_qos_time(profile.liveliness_lease_duration)),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def subscription_qos(profiles):
    """A QoS that matches every offer: reliable / transient local only when all offers are.

    The depth is deep (1000) so that the history a transient-local publisher replays to a late
    subscriber, and bursts of several messages per step, are all kept until written.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
