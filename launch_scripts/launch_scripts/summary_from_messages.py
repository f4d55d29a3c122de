"""A run's summary and event log rebuilt from the swarm's public topics only.

Shared by the `monitor` node (live, or a bag replayed with `ros2 bag play`) and `caepso report BAG`
(offline, rosbags): both turn each message into a plain dict with the *_dict functions below and
feed it to RunSummary, which knows nothing of ROS. The *_dict functions read message attributes
only, so they take rclpy messages and rosbags' deserialised messages alike.

Only message contents count (steps, states, counters), never arrival times, so a live swarm and a
replayed bag give the same result.

RunSummary.summary() has the keys of the run's own summary.json that the topics carry, with the
same values:
  survivors, rescued, eliminated, alive   the last /world/ground_truth (else /world/status)
  rescue_steps                            sorted end_step of the rescued survivors (ground truth)
  steps_run                               the step of the believed FINISHED status, else the last
                                          step any other message names
  collisions                              the collision events seen on /world/events
  radio                                   delivered, out_of_range, lost, rejected_* (/radio/stats)
  seed, noise, scenario, robots           /world/description
It cannot know (no public topic carries them): mapped_fraction, wall_s, steps_per_s (the run's
mean; the status gives one per status period), ended, failure, rejected, ignored, reasks,
radio_pending, controllers, radio.sent, radio.expired, and what the launchers add (controller,
engine, domain_id, knowledge, bag, robots_per_process, robot_exits, launcher_wall_s, config_key).
It does not rebuild event_counts (events() has the log) nor robots_lost (the last status has it).
UNKNOWN_KEYS lists all these, and test_bags checks that every key of a run's summary.json is there
or in SUMMARY_KEYS. collisions and the event log are complete only when every /world/events batch
was received: a subscriber that joins late gets the last 1000 batches (the topic's depth).

Anyone on the domain can publish on these topics (docs/SECURITY.md), so the end of a run is not
one message's word: a FINISHED status is believed only when
  - the description is known and the status's step is within its max_steps,
  - the ground truth of that very step is in and gives the status's counts,
  - the world's own end rule holds there (max_steps reached, or no survivor alive with
    end_when_done), and
  - no message names a later step (a world that finished publishes nothing beyond its end).
A FINISHED that fails any of these is a claim, kept apart (claims()) and never the run's status.
So the world's honest FINISHED of an interrupted run (Ctrl-C, join timeout) is not a finish here
either: such a run has no result.
"""
from caepso_common.conversions import EVENT_KINDS, constant_names
from caepso_msgs.msg import RadioStats, SurvivorState, WorldStatus

# The codes and names the .msg files define, taken from the generated classes (no copy to drift).
STATES = constant_names(WorldStatus)        # a WorldStatus state's name, by its code
WAITING, RUNNING, FINISHED = WorldStatus.WAITING, WorldStatus.RUNNING, WorldStatus.FINISHED
ALIVE, RESCUED, ELIMINATED = SurvivorState.ALIVE, SurvivorState.RESCUED, SurvivorState.ELIMINATED
# The radio's counters: the RadioStats fields after its header and step, in the .msg's order.
RADIO_KEYS = tuple(name for name in RadioStats.get_fields_and_field_types() if name not in ('header', 'step'))
SUMMARY_KEYS = ('survivors', 'rescued', 'eliminated', 'alive', 'steps_run', 'collisions',
                'rescue_steps', 'radio', 'seed', 'noise', 'scenario', 'robots')
UNKNOWN_KEYS = ('mapped_fraction', 'wall_s', 'steps_per_s', 'ended', 'failure', 'rejected', 'ignored',
                'reasks', 'radio_pending', 'controllers', 'radio.sent', 'radio.expired', 'controller',
                'engine', 'domain_id', 'knowledge', 'bag', 'robots_per_process', 'robot_exits',
                'launcher_wall_s', 'config_key', 'event_counts', 'robots_lost')


# ---- messages -> dicts (attribute access only: rclpy and rosbags messages alike) ---------------

def status_dict(msg):
    """WorldStatus message -> plain dict (what RunSummary keeps)."""
    return {'step': int(msg.step), 'state': int(msg.state), 'survivors': int(msg.survivors),
            'rescued': int(msg.rescued), 'eliminated': int(msg.eliminated), 'alive': int(msg.alive),
            'steps_per_s': float(msg.steps_per_s), 'robots_joined': int(msg.robots_joined),
            'robots_expected': int(msg.robots_expected),
            'robots_late': [int(i) for i in msg.robots_late],
            'robots_lost': [int(i) for i in msg.robots_lost]}


def event_dict(e):
    """One WorldEvent as the run's events.jsonl writes it (protocol.Event.as_dict)."""
    if not 0 <= int(e.kind) < len(EVENT_KINDS):
        raise ValueError(f'event kind {int(e.kind)} unknown (0..{len(EVENT_KINDS) - 1})')
    return {'step': int(e.step), 'kind': EVENT_KINDS[int(e.kind)], 'robot_id': int(e.robot_id),
            'other_id': int(e.other_id), 'x': float(e.position.x), 'y': float(e.position.y),
            'best_direction': int(e.best_direction), 'positive': bool(e.positive),
            'correct': bool(e.correct)}


def events_dict(msg):
    """WorldEvents message -> {'step', 'events'}: one step's events as dicts."""
    return {'step': int(msg.step), 'events': [event_dict(e) for e in msg.events]}


def truth_dict(msg):
    """GroundTruth message -> plain dict: every survivor's position, type, state and end."""
    return {'step': int(msg.step),
            'survivors': [{'id': int(s.id), 'x': float(s.position.x), 'y': float(s.position.y),
                           'type': int(s.survivor_type), 'elimination_step': int(s.elimination_step),
                           'state': int(s.state), 'rescued_by': int(s.rescued_by),
                           'end_step': int(s.end_step)} for s in msg.survivors]}


def radio_dict(msg):
    """RadioStats message -> plain dict of the radio's counters."""
    d = {k: int(getattr(msg, k)) for k in RADIO_KEYS}
    d['step'] = int(msg.step)
    return d


def _end_when_done(parameters):
    """end_when_done from WorldDescription.parameters ("name=value" lines); the world's default True."""
    for line in parameters:
        name, _, value = str(line).partition('=')
        if name == 'end_when_done':
            return value.strip().lower() in ('true', '1')
    return True


def description_dict(msg):
    """WorldDescription message -> plain dict (seed, map, noise, scenario, robots, obstacles ...)."""
    return {'end_when_done': _end_when_done(msg.parameters), 'seed': int(msg.seed), 'size': int(msg.width),
            'area_size': int(msg.area_size),
            'noise': str(msg.noise_mode), 'scenario': str(msg.scenario), 'max_steps': int(msg.max_steps),
            'robot_ids': [int(i) for i in msg.robot_ids], 'robot_types': [int(t) for t in msg.robot_types],
            'robot_start': [[float(p.x), float(p.y)] for p in msg.robot_start],
            'obstacles': [[float(p.x), float(p.y)] for p in msg.obstacles]}


# ---- the summary --------------------------------------------------------------------------------

MAX_CLAIMS = 64   # FINISHED claims kept (RunSummary.add_status)


class RunSummary:
    """Accumulates the public messages of one run; summary() and events() at any time."""

    def __init__(self):
        self.description_msg = None
        self.truth = None
        self.status = None
        self.radio = None
        self._batches = {}   # step -> events of that step (one WorldEvents per step; a replay overwrites)
        self._last_step = 0
        self._claims = []    # FINISHED statuses, believed only once confirmed (module docstring)
        self.refused = 0     # statuses refused outright (a step beyond max_steps, an unknown state)

    @property
    def last_step(self):
        """The latest step a message other than a FINISHED claim has named."""
        return self._last_step

    def _saw_step(self, step):
        self._last_step = max(self._last_step, step)

    def add_description(self, d):
        """Take the run's description; later messages are checked against its max_steps."""
        self.description_msg = d

    def _beyond(self, step):
        """A step no message of this run can name (beyond max_steps): refused, counted."""
        if self.description_msg is not None and step > self.description_msg['max_steps']:
            self.refused += 1
            return True
        return False

    def add_ground_truth(self, d):
        """Take a ground-truth message, the latest one kept; False if refused (a step beyond
        max_steps)."""
        if self._beyond(d['step']):
            return False
        if self.truth is None or d['step'] >= self.truth['step']:
            self.truth = d
        self._saw_step(d['step'])

    def add_status(self, d):
        """Take a status; False if refused (unknown state, or a step beyond the run's max_steps)."""
        if d['state'] not in (WAITING, RUNNING, FINISHED):
            self.refused += 1
            return False
        if self._beyond(d['step']):
            return False
        if d['state'] == FINISHED:
            # a claim until the truth confirms it (finish()); it never becomes the status by itself,
            # and its step does not count as seen (a claim at max_steps must not refute an honest
            # earlier end)
            if d not in self._claims:
                self._claims.append(d)
                # a flood of distinct fakes must not make every later message cost more (claims()
                # and finish() look at each claim): the oldest go. An honest FINISHED is the run's
                # last status, and a peer that floods can keep the run from ending anyway
                # (docs/SECURITY.md)
                del self._claims[:-MAX_CLAIMS]
            return True
        if self.status is None or (d['step'], d['state']) >= (self.status['step'], self.status['state']):
            self.status = d
        self._saw_step(d['step'])
        return True

    def add_radio(self, d):
        """Take a radio-stats message, the latest one kept; False if refused (a step beyond
        max_steps)."""
        if self._beyond(d['step']):
            return False
        if self.radio is None or d['step'] >= self.radio['step']:
            self.radio = d
        self._saw_step(d['step'])

    def add_events(self, d):
        """Take one step's events (a replay of the step overwrites them); False if refused (a step
        beyond max_steps)."""
        if self._beyond(d['step']):
            return False
        self._batches[d['step']] = list(d['events'])
        self._saw_step(d['step'] + 1)   # the events of step t are produced as the world becomes t + 1

    def _confirms(self, claim):
        """Why a FINISHED claim is not believed now ('' when it is): the module docstring's rules."""
        d, t, step = self.description_msg, self.truth, claim['step']
        if d is None:
            return 'no world description to check it against'
        if step > d['max_steps']:
            return f'step {step} is beyond max_steps {d["max_steps"]}'
        if t is None or t['step'] != step:
            return f'no ground truth of step {step}'
        states = [s['state'] for s in t['survivors']]
        counts = (len(states), states.count(RESCUED), states.count(ELIMINATED), states.count(ALIVE))
        if counts != (claim['survivors'], claim['rescued'], claim['eliminated'], claim['alive']):
            return f'its counts differ from the ground truth of step {step}'
        if not (step == d['max_steps'] or (d.get('end_when_done', True) and counts[3] == 0)):
            return f'the world does not end at step {step} (max_steps {d["max_steps"]}, {counts[3]} alive)'
        if self._last_step > step:
            return f'messages of step {self._last_step} came after it'
        return ''

    def finish(self):
        """The believed FINISHED status (a dict), or None."""
        for claim in sorted(self._claims, key=lambda c: c['step'], reverse=True):
            if not self._confirms(claim):
                return claim
        return None

    def claims(self):
        """[(FINISHED status, why it is not believed)] of every claim not believed now."""
        return [(c, why) for c in self._claims if (why := self._confirms(c))]

    def claim_steps(self):
        """The steps of the FINISHED claims kept, believed or not (for what a watcher keeps per claim)."""
        return {c['step'] for c in self._claims}

    @property
    def finished(self):
        """Whether a FINISHED status is believed (confirmed by the ground truth)."""
        return self.finish() is not None

    def last_status(self):
        """The status to show: the believed FINISHED, else the latest WAITING/RUNNING status."""
        return self.finish() or self.status

    def settled(self):
        """True once the final ground truth and radio counters are in (FINISHED status believed)."""
        end = self.finish()
        if end is None:
            return False
        step = end['step']
        return (self.truth is not None and self.truth['step'] >= step
                and self.radio is not None and self.radio['step'] >= step)

    def events(self):
        """Every event seen, in the order the world produced them (events.jsonl order)."""
        return [e for step in sorted(self._batches) for e in self._batches[step]]

    def counts(self):
        """(survivors, rescued, eliminated, alive, rescue_steps) from the latest truth, else status."""
        if self.truth is not None:
            states = [s['state'] for s in self.truth['survivors']]
            rescue_steps = sorted(s['end_step'] for s in self.truth['survivors'] if s['state'] == RESCUED)
            return (len(states), states.count(RESCUED), states.count(ELIMINATED), states.count(ALIVE),
                    rescue_steps)
        if self.last_status() is not None:
            s = self.last_status()
            return s['survivors'], s['rescued'], s['eliminated'], s['alive'], None
        return None, None, None, None, None

    def summary(self):
        """The keys of the run's summary.json that the topics carry (see the module docstring)."""
        survivors, rescued, eliminated, alive, rescue_steps = self.counts()
        out = {'survivors': survivors, 'rescued': rescued, 'eliminated': eliminated, 'alive': alive,
               'steps_run': self.finish()['step'] if self.finished else self._last_step,
               'collisions': sum(1 for e in self.events() if e['kind'] == 'collision')}
        if rescue_steps is not None:
            out['rescue_steps'] = rescue_steps
        if self.radio is not None:
            out['radio'] = {k: self.radio[k] for k in RADIO_KEYS}
        d = self.description_msg
        if d is not None:
            out.update(seed=d['seed'], noise=d['noise'], scenario=d['scenario'], robots=len(d['robot_ids']))
        return {k: v for k, v in out.items() if v is not None}

    def status_line(self):
        """One line: step, state, rescued, eliminated, alive, steps/s (of the last status)."""
        s = self.last_status()
        if s is None:
            return 'no status yet'
        state = STATES[s['state']] if 0 <= s['state'] < len(STATES) else str(s['state'])
        line = (f'step {s["step"]} {state}: rescued {s["rescued"]}/{s["survivors"]}, eliminated '
                f'{s["eliminated"]}, alive {s["alive"]}, {s["steps_per_s"]:.0f} steps/s')
        if s['state'] == WAITING:
            line += f', robots {s["robots_joined"]}/{s["robots_expected"]} joined'
        if s['robots_lost']:
            line += f', lost {s["robots_lost"]}'
        return line
