# Something a robot detects within its detection radius (the world's detection_radius, 5 px by
# default, SPEC 1.5).

uint8 SURVIVOR=0
uint8 OBSTACLE=1

# SURVIVOR or OBSTACLE.
uint8 kind
# Survivor or obstacle id (index into the world description's lists), >= 0.
int32 id
# Position in frame "map", px (1 px = 1 m); z is always 0.
geometry_msgs/Point position
# Survivor type (heterogeneous scenario: 0 or 1; homogeneous: 0); -1 for obstacles.
int32 survivor_type
# Survivors: the step at which it is eliminated unless rescued (what a robot perceives of a
# survivor it detects, SPEC 2.6); obstacles: 0.
uint32 elimination_step
