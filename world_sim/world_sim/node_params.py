"""The world node's own parameters (how it runs the protocol, what it writes), beside WorldConfig
(the world and radio the run simulates). Pure: no rclpy.

Each field's text is its ROS parameter's description (caepso_common.ros_params.declare_dataclass), so
`ros2 param describe /world lockstep_timeout` says what this file says, and validate() names a
wrong one in one line, as WorldConfig.validate() does.
"""
import math
from dataclasses import dataclass

from caepso_common.fielddoc import doc

from .core.swarm_step import STEP_MODES

MISSIONS = ('one', 'action')
EXECUTORS = ('events', 'single')


@dataclass(frozen=True)
class WorldNodeParams:
    """The `world` node's parameters that are not part of the simulated world (see the module)."""

    mode: str = doc('lockstep', 'lockstep: a step advances when every robot answered it; realtime: fixed rate, '
                                'robots act on the latest observation.')
    lockstep_timeout: float = doc(5.0, 'Seconds (wall) a step waits for a robot before holding it still (> 0).',
                                  low=0.0)
    lost_after: int = doc(10, 'Late steps in a row after which a robot is declared lost (>= 1).', low=1)
    rejoin_limit: int = doc(2, 'Times in one run a robot lost after lost_after late steps may join again; lost '
                               'once more, it stays lost for the rest of the run (a deaf robot costs at most '
                               '(rejoin_limit + 1) x lost_after deadlines). A robot that left or whose process '
                               'died is not counted: it costs no deadlines (>= 0).', low=0)
    gone_check_after: float = doc(1.0, 'Seconds a robot is waited for before the world checks whether its process '
                                       'is gone (a robot on this host whose process died is lost at once; 0: never '
                                       'check).', low=0.0)
    join_timeout: float = doc(0.0, 'Seconds to wait for all robots to join before giving up (0: forever).', low=0.0)
    step_duration: float = doc(0.1, 'Sim time of one step in seconds, published on /clock (> 0).', low=0.0)
    realtime_rate: float = doc(50.0, 'Steps per second in realtime mode (> 0).', low=0.0)
    lockstep_rate: float = doc(0.0, 'Most steps per second in lockstep mode (0: no limit, a step closes when every '
                                    'robot answered it). A paced run has the same events; it lasts at least '
                                    'max_steps / lockstep_rate seconds, to watch it or to make it last as long on '
                                    'a fast machine as on a slow one (>= 0).', low=0.0)
    publish_period: int = doc(10, 'Steps between /world/area_credits and visualization messages (>= 1).', low=1)
    status_period: int = doc(100, 'Steps between /world/status messages (>= 1).', low=1)
    executor: str = doc('events', 'Executor: events (rclpy.experimental.EventsExecutor, fast) or single.')
    output_dir: str = doc('', 'Directory for summary.json, events.jsonl, trajectories.npz ("": none).')
    robot_config_key: str = doc('', 'sha256 config key every robot must join with (caepso_common.joinkey: its '
                                    'controller, parameters and knowledge content; the launchers set it): a robot '
                                    'with another is refused. "": not checked (the map and swarm parameters a robot '
                                    'sends still are).')
    wait_for_recorder: str = doc('', 'Node name of a recorder (/caepso_recorder: caepso record; /rosbag2_recorder: '
                                     'ros2 bag record) that must subscribe every swarm topic before step 0, so that '
                                     'a bag holds the whole run, joins included ("": start without waiting).')
    missions: str = doc('one', 'one: run one mission when every robot joined, then exit; action: stay up and run '
                               'a mission for each goal of the /world/run_mission action (caepso_msgs/RunMission), '
                               'each in its own folder mission-<n> under output_dir.')
    feedback_period: float = doc(0.5, 'Seconds (wall) between the feedback messages of a mission run by action (> 0).')

    @property
    def step_ns(self):
        """step_duration in integer nanoseconds (sim time of a step on /clock and in stamps)."""
        return int(round(self.step_duration * 1e9))

    @property
    def recorder_node(self):
        """wait_for_recorder as a fully qualified node name ('' when not waiting)."""
        name = self.wait_for_recorder
        return name if not name or name.startswith('/') else '/' + name

    def validate(self):
        """Check every value; returns self, or raises ValueError with one line naming the parameter."""
        checks = ((self.mode in STEP_MODES, 'mode', f'must be one of {", ".join(STEP_MODES)}'),
                  (self.missions in MISSIONS, 'missions', f'must be one of {", ".join(MISSIONS)}'),
                  (math.isfinite(self.feedback_period) and self.feedback_period > 0, 'feedback_period',
                   'must be a finite number > 0'),
                  (self.executor in EXECUTORS, 'executor', f'must be one of {", ".join(EXECUTORS)}'),
                  (self.lockstep_timeout > 0, 'lockstep_timeout', 'must be > 0'),
                  (self.lost_after >= 1, 'lost_after', 'must be >= 1'),
                  (self.rejoin_limit >= 0, 'rejoin_limit', 'must be >= 0'),
                  (self.join_timeout >= 0, 'join_timeout', 'must be >= 0'),
                  (math.isfinite(self.gone_check_after) and self.gone_check_after >= 0, 'gone_check_after',
                   'must be a finite number >= 0'),
                  # inf passes "> 0" and fails far away, naming nothing (int(inf) nanoseconds)
                  (math.isfinite(self.step_duration) and self.step_ns > 0, 'step_duration',
                   'must be a finite number > 0'),
                  (math.isfinite(self.realtime_rate) and self.realtime_rate > 0, 'realtime_rate',
                   'must be a finite number > 0'),
                  (math.isfinite(self.lockstep_rate) and self.lockstep_rate >= 0, 'lockstep_rate',
                   'must be a finite number >= 0'),
                  (self.publish_period >= 1, 'publish_period', 'must be >= 1'),
                  (self.status_period >= 1, 'status_period', 'must be >= 1'))
        for ok, name, why in checks:
            if not ok:
                raise ValueError(f'invalid parameter {name}={getattr(self, name)!r}: {why}')
        return self
