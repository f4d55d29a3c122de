# Small, human-readable status of the run, on /world/status.

uint8 WAITING=0
uint8 RUNNING=1
uint8 FINISHED=2

std_msgs/Header header
uint32 step
# 0 WAITING (for robots to join, or for the recorder: wait_for_recorder), 1 RUNNING, 2 FINISHED
# (the constants above; `ros2 topic echo` shows the number).
uint8 state
# Robots that joined so far, also while WAITING (each join is published at once).
uint32 robots_joined
uint32 robots_expected
uint32 survivors
uint32 rescued
uint32 eliminated
# Survivors still alive and not rescued.
uint32 alive
# Steps per wall-clock second over the last status period.
float64 steps_per_s
# Robots that missed a lockstep deadline and were held still (ids).
int32[] robots_late
# Robots declared lost (silent for lost_after steps).
int32[] robots_lost
# Ids the world still waits for before step 0 (not joined, or their topics not matched yet).
int32[] robots_missing
# Joins refused lately (the newest 16), each "instance<TAB>reason": a robot that finds its own
# instance here exits with that line (a second live robot with a taken id, another configuration);
# the run goes on.
string[] refused
