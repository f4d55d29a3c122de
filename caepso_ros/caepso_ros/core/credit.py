"""Credit assignment (SPEC 4.2 c): the reward/punishment that replaces a benchmark fitness.

Per step, from what the robot perceives:
  +reward_rescue (10)    per survivor id in obs.rescued_ids;
  +reward_positive (1)   when the perceived credit of the current area (window_credit[WINDOW_CENTER]) > 0;
  -punish_idle (1)       once the robot has gone t_idle (100) steps without finding a survivor;
  -punish_collision (5)  when obs.collided (the last move was blocked).

The idle counter counts the steps since the robot last detected a survivor it can rescue or
rescued one [C]: it is incremented every step without such a find and the punishment applies from
the step at which it reaches t_idle (steps 1..t_idle-1 of idleness are free, step t_idle is the
first punished one). The positive-area reward does not reset it, or a robot in a falsely positive
area would never be punished [C]. A survivor of another type (heterogeneous swarm) does not reset
it either: the robot cannot rescue it, it asks for help and must move on [C].

R and P are magnitudes (R, P >= 0): the total reward and the total punishment.
"""


class CreditAssignment:
    """The credit-assignment bookkeeping of one robot (the rules are in this module's docstring):
    the step's reward, the totals R and P, and the idle counter."""
    __slots__ = ('reward_rescue', 'reward_positive', 'punish_idle', 'punish_collision', 't_idle',
                 'total_reward', 'total_punishment', 'idle', 'last')

    def __init__(self, params):
        self.reward_rescue = float(params.reward_rescue)
        self.reward_positive = float(params.reward_positive)
        self.punish_idle = float(params.punish_idle)
        self.punish_collision = float(params.punish_collision)
        self.t_idle = int(params.t_idle)
        self.total_reward = 0.0
        self.total_punishment = 0.0
        self.idle = 0          # steps since the last find (detection of a rescuable survivor, rescue)
        self.last = 0.0        # this step's reward minus punishment

    def update(self, n_rescued, positive, found, collided):
        """Book one step; returns the step's reward minus punishment.

        n_rescued: survivors rescued (len(obs.rescued_ids)); positive: the current area's perceived
        credit > 0; found: a rescuable survivor detected or rescued this step; collided: obs.collided.
        """
        reward = 0.0
        punish = 0.0
        if n_rescued:
            reward += self.reward_rescue * n_rescued
        if positive:
            reward += self.reward_positive
        if found or n_rescued:
            self.idle = 0
        else:
            self.idle += 1
            if self.idle >= self.t_idle:
                punish += self.punish_idle
        if collided:
            punish += self.punish_collision
        self.total_reward += reward
        self.total_punishment += punish
        self.last = reward - punish
        return self.last

    def punish(self, amount):
        """An extra punishment in this step (e.g. the suspend factor)."""
        self.total_punishment += amount
        self.last -= amount

    def ratio(self):
        """(R - P) / (R + P + 1), the reward part of expertness, in (-1, 1)."""
        r, p = self.total_reward, self.total_punishment
        return (r - p) / (r + p + 1.0)
