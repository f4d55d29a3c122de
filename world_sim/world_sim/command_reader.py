"""Reading a robot's /robot_<i>/command: from the bytes DDS hands over to a checked protocol.Command.

The world reads commands raw (a subscription with raw=True), because anyone on the domain can
write on a robot's command topic and a flood must cost microseconds per message: a
command claiming another robot's id or a past step is refused from the first bytes
(conversions.peek_after_header) before anything is deserialized; an honest one is read with struct
(conversions.command_from_cdr), and what that does not recognise exactly takes rclpy's own path.
Each outcome is one of the verdicts below, which the world node counts and logs.
"""
from rclpy.serialization import deserialize_message
from caepso_msgs import msg as msgs

from caepso_common import conversions, validation


class ReadCommand:
    """What the world reads of a RobotCommand read by conversions.command_from_cdr (the fields
    rclpy's message would give: the command, its outbox_count, failure and robot_id)."""
    __slots__ = ('cmd', 'outbox_count', 'failure', 'robot_id')

    def __init__(self, cmd, outbox_count, failure):
        self.cmd, self.outbox_count, self.failure, self.robot_id = cmd, outbox_count, failure, cmd.robot_id

    def command(self):
        """The protocol.Command (the `convert` of a ReadCommand)."""
        return self.cmd


def read_command_bytes(data, robot_id, robots, step, screen):
    """The serialized command on /robot_<robot_id>/command, read. Returns one of
    ('spoofed', claimed id), ('stale', None), ('unreadable', why) or ('message', (msg, convert)),
    msg with RobotCommand's fields and convert(msg) its protocol.Command. screen: whether to refuse
    other robots' ids and steps before `step` from the first bytes (a lockstep run under way)."""
    if screen:
        head = conversions.peek_after_header(data, '<Ii')
        if head is not None:
            head_step, claimed = head
            if 0 <= claimed < robots and claimed != robot_id:
                return 'spoofed', claimed
            if claimed == robot_id and head_step < step:
                return 'stale', None
    fast = conversions.command_from_cdr(data)
    if fast is not None:
        return 'message', (ReadCommand(*fast), ReadCommand.command)
    try:
        return 'message', (deserialize_message(data, msgs.RobotCommand), conversions.command_from_msg)
    except Exception as e:  # a malformed message must never take the world down
        return 'unreadable', type(e).__name__


def checked_command(robot_id, msg, convert, robots, grid):
    """(protocol.Command, None), or (None, why) for a command that fails validation.check_command or
    claims another robot's id than its topic's."""
    try:
        cmd = convert(msg)
        why = validation.check_command(cmd, robots, grid)
        if why is None and cmd.robot_id != robot_id:
            why = f'claims robot_id {cmd.robot_id}'
    except Exception as e:  # a malformed message must never take the world down
        cmd, why = None, f'unreadable ({e})'
    return (None, why) if why else (cmd, None)
