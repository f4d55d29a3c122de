# Ground truth of one survivor.

uint8 ALIVE=0
uint8 RESCUED=1
uint8 ELIMINATED=2

int32 id
# Position in frame "map", px (integer pixel).
geometry_msgs/Point position
# Type a rescuer must have (0 in the homogeneous scenario).
int32 survivor_type
# Step at which it is eliminated if not rescued, in [elimination_min, elimination_max] (5000,
# 20000 by default).
uint32 elimination_step
# ALIVE, RESCUED or ELIMINATED.
uint8 state
# Robot that rescued it (-1 unless RESCUED) and the step (0 unless RESCUED or ELIMINATED).
int32 rescued_by
uint32 end_step
