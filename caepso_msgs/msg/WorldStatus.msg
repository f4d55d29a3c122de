# Small, human-readable status of the run, on /world/status.

uint8 WAITING=0
uint8 RUNNING=1
uint8 FINISHED=2

std_msgs/Header header
uint32 step
# WAITING (for robots to join), RUNNING or FINISHED.
uint8 state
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
