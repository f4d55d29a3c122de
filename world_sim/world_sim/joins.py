"""The world node's robots joining and leaving: who joined with which controller and instance, the
joins refused (core.admission's rules), restarts, leaves, and the wait for every robot before step 0.

The joins outlive a run (a world serving missions keeps its robots); what a join or a leave does to
the run under way goes to that run (core.world_run.WorldRun, set by the node for each run): a
restarted or leaving robot leaves its swarm step, a lost one that joins again is taken back.
"""
import time
from collections import deque

from .core.admission import join_refusal
from .log_limit import warn_limited
from .process_liveness import instance_gone

# s between two looks, before step 0, at whether the joined robots' processes still run
JOINED_CHECK_PERIOD = 0.5
# s the world waits before step 0 after refusing a join: the refused process reads its refusal and
# exits, and must not be running when the first observations go out on the id it shares
REFUSED_SETTLE = 3.0
# s between two "waiting for robots [...]" lines before step 0
WAITING_LOG_PERIOD = 5.0
REFUSED_KEPT = 16        # refusals named on /world/status


class Joins:
    """The joins of a world node (module docstring). It is handed what it uses: the node's
    parameters and join key values, its logger, the liveness and recorder-wait helpers, and
    callbacks: publish_status() (the run's current state), advance() (close the step if it may
    close), writers(i) (writers on robot i's join topic) and matched(i) (robot i's topics all
    matched)."""

    def __init__(self, params, world_values, logger, liveness, recorder_wait, *, publish_status, advance, writers,
                 matched):
        self.params = params
        self.world_values = world_values
        self.logger = logger
        self.liveness = liveness
        self.recorder_wait = recorder_wait
        self.publish_status, self.advance, self.writers, self.matched = publish_status, advance, writers, matched
        self.serves_missions = params.missions == 'action'
        self.joined = {}              # robot id -> the controller it joined with
        self.instances = {}           # robot id -> the instance (Join.instance) it runs with
        self.left = set()             # instances that said they leave
        self.refused = deque(maxlen=REFUSED_KEPT)   # "instance<TAB>reason" of joins refused (/world/status)
        self._told = set()            # (instance, kind) of refusals already logged: one line each
        self.run = self.silent = None  # the run under way (WorldRun) and its SilentRobots: set_run

    def set_run(self, run, silent):
        """The run joins and leaves go to from now on, and its SilentRobots (when a robot spoke last)."""
        self.run, self.silent = run, silent
        self._joined_checked = self._waiting_logged = 0.0

    def get_logger(self):
        """The node's logger (warn_limited's)."""
        return self.logger

    def on_join(self, robot_id, msg):
        """A Join on /robot_<robot_id>/join: a robot comes, comes back, restarts, or leaves."""
        run = self.run
        if msg.leaving:
            self.on_leave(robot_id, msg)
            return
        if run.finished and not self.serves_missions:
            return          # a robot that starts now gets the run's done observation (latched)
        if msg.instance and msg.instance in self.left:
            # a join its process sent while it left (they are re-sent on a timer): a left instance
            # exits, so taking it back would only lose it again once it is gone
            run.ignored['join_after_leave'] += 1
            return
        known = self.instances.get(robot_id)
        newcomer = bool(msg.instance and known and msg.instance != known)
        refusal = join_refusal(
            robot_id, msg, run.world.robot_types[robot_id], self.world_values, self.params.robot_config_key,
            newcomer and self._instance_alive(robot_id, known), run.config.scenario)
        if refusal is not None:
            self._refuse(msg, refusal)
            return
        if newcomer:
            # the instance it replaces left or is gone: a restart, which takes its place
            self.logger.info(f'robot {robot_id} restarted (instance {msg.instance[:80]}): its previous '
                             f'instance is gone')
            if run.running and run.swarm.leave(robot_id):
                run.why_lost[robot_id] = 'its previous instance is gone: a new one joins'
                self.advance()
        if msg.instance:
            self.instances[robot_id] = msg.instance
        if robot_id not in self.joined:
            self.joined[robot_id] = msg.controller
            self.logger.info(f'robot {robot_id} joined ({msg.controller})')
            if not run.started:
                self.publish_status()   # robots_joined: whoever debugs a hang reads it
        self.recorder_wait.joined(robot_id)
        if run.running and robot_id in run.swarm.lost:
            self._taken_back(run, robot_id)

    def _taken_back(self, run, robot_id):
        swarm, step = run.swarm, run.world.step
        if swarm.rejoin(robot_id):
            self.logger.info(f'robot {robot_id} joins again during step {step}: taking part from step {step + 1}')
        elif robot_id in swarm.given_up and robot_id not in run.given_up_told:
            run.given_up_told.add(robot_id)
            self.logger.warning(
                f'robot {robot_id} was lost {swarm.late_losses[robot_id]} times after {self.params.lost_after} '
                f'late steps: it stays lost for the rest of the run (rejoin_limit {self.params.rejoin_limit})')

    def _instance_alive(self, robot_id, instance):
        """Whether the instance robot_id runs with may still be alive (a newcomer is then a second
        robot): not if it said it leaves or names a local process that is gone; else, for an
        instance on another host, alive unless the run lost it or, before step 0, unless it is the
        only writer on the join topic."""
        if instance in self.left or instance_gone(instance):
            return False
        if self.run.started:
            return robot_id not in self.run.swarm.lost
        return self.writers(robot_id) > 1

    def _refuse(self, msg, refusal):
        """A refused join: counted, told to the robot (/world/status refused), logged once per
        instance and reason; the run goes on."""
        self.run.rejected['join'] += 1
        instance = str(msg.instance or '')[:120]
        if refusal.kind == 'claims' or not instance:
            warn_limited(self, refusal.text)
            return
        self.run.refused_at = time.monotonic()
        if (instance, refusal.kind) in self._told:
            return
        if len(self._told) > 10000:
            self._told.clear()
        self._told.add((instance, refusal.kind))
        self.logger.error(refusal.text)
        self.refused.append(f'{instance}\t{refusal.text}')
        self.publish_status()

    def on_leave(self, robot_id, msg):
        """A robot instance says it leaves (SIGINT, SIGTERM, its normal end): lost at once."""
        run = self.run
        if not msg.instance or msg.instance != self.instances.get(robot_id):
            run.ignored['leave_other'] += 1     # an old instance's, or a stranger's
            return
        if msg.instance in self.left:
            return                          # it says so more than once
        self.left.add(msg.instance)
        if run.finished and not self.serves_missions:
            return          # its normal end: the world's process waits for these (world_process)
        if not run.started:
            self._drop(robot_id, 'left')
            return
        if run.swarm.leave(robot_id):
            step = run.world.step
            if self.params.mode == 'lockstep':
                waited = time.monotonic() - self.silent.step_published_at()
                why = f'left (it said so) during step {step}: lost now, after the step waited {waited:.3f} s for it'
            else:
                since = time.monotonic() - self.silent.heard_at(robot_id)
                why = f'left (it said so) at step {step}: lost now, {since:.3f} s after its last command'
            self.logger.warning(f'robot {robot_id} {why}')
            run.why_lost[robot_id] = None      # said: the step's close says nothing more
            self.advance()

    def _drop(self, robot_id, why):
        """Before step 0: robot_id's instance left or is gone, so it no longer counts as joined."""
        self.joined.pop(robot_id, None)
        self.instances.pop(robot_id, None)
        self.logger.warning(f'robot {robot_id} {why} before step 0: no longer counted as joined; '
                            f'waiting for robot {robot_id} again')
        self.publish_status()

    def missing(self):
        """Ids the world still waits for before step 0 (not joined, or not matched yet)."""
        return [i for i in self.run.world.robot_ids if not (i in self.joined and self.matched(i))]

    def before_start(self):
        """The wait before step 0, on the node's tick: 'start' when every robot joined and matched
        (and a refused one had time to exit, and the recorder is ready), 'timeout' after
        join_timeout, else None (the robots still missing said now and then)."""
        run, now = self.run, time.monotonic()
        if now - self._joined_checked >= JOINED_CHECK_PERIOD:
            # a joined robot whose process is gone drops out of the count
            self._joined_checked = now
            for i in sorted(self.joined):
                if self.liveness.robot_gone(i, self.instances.get(i)):
                    self._drop(i, 'is gone (its process ended)')
        settled = run.refused_at is None or now - run.refused_at >= REFUSED_SETTLE
        missing = self.missing()
        if not missing and settled and self.recorder_wait.ready():
            return 'start'
        timeout = self.params.join_timeout
        if timeout and now - run.t_created > timeout:
            self.logger.error(f'robots {missing} did not join within {timeout} s')
            return 'timeout'
        if missing and now - self._waiting_logged >= WAITING_LOG_PERIOD:
            self._waiting_logged = now
            self.logger.info(f'waiting for robots {missing} to join ({len(self.joined)} of '
                             f'{run.config.robots} joined)')
            self.publish_status()
        return None
