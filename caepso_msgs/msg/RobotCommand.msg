# A robot's answer to one observation: its velocity for the step and what it did.
# Published on /robot_<id>/command; the world applies all commands of a step at once.

uint8 EXPLORE=0
uint8 EXPLOIT=1
uint8 BOUNDARY=2
uint8 HELP=3
uint8 SWEEP=4

# stamp: sim time of the step answered; frame_id: "map".
std_msgs/Header header
# Step answered (equals the observation's step).
uint32 step
int32 robot_id
# Requested velocity, px/step; the world clamps its norm to vmax (1 px/step by default). z ignored.
geometry_msgs/Vector3 velocity
# Behaviour constant above.
uint8 behaviour
# Area the robot is heading to or exploiting; -1, -1 when none.
int32 target_row
int32 target_col
# Area choices made at this step (0 or 1 element).
AreaChoice[] area_choices
# Reward (+) or punishment (-) the robot assigned itself for the last step (SPEC 4.2 c).
float64 reward
# Running totals of reward (R >= 0) and punishment (P >= 0).
float64 total_reward
float64 total_punishment
# Expertness E (SPEC 4.3 e); 0 for controllers without a mask.
float64 expertness
# How many outbox messages (knowledge + help) the robot published for this step before this
# command. The radio waits for them before it routes, so the step stays deterministic.
uint32 outbox_count
# Empty, or why this robot's controller failed at this step (an exception: a bug, or an input the
# checks let through; the robot holds still). The world then ends the run as failed: no result is
# reported from a run in which a robot could not decide.
string failure
