# One thing that happened in the world. Batched per step in WorldEvents on /world/events.

uint8 RESCUED=0
uint8 ELIMINATED=1
uint8 COLLISION=2
uint8 HELP_REQUEST=3
uint8 HELP_ACK=4
uint8 AREA_CHOICE=5
uint8 ROBOT_JOINED=6
uint8 ROBOT_LOST=7
uint8 ROBOT_LATE=8
uint8 KNOWLEDGE_SHARE=9

uint32 step
uint8 kind
# Robot involved (-1 if none): rescuer, robot that collided, requester, chooser, ...
int32 robot_id
# Second id (-1 if none): survivor id (RESCUED, ELIMINATED), helper id (HELP_ACK),
# chosen direction (AREA_CHOICE), receiver count (KNOWLEDGE_SHARE).
int32 other_id
# Where it happened (frame "map", px).
geometry_msgs/Point position
# AREA_CHOICE: best direction by true credit (0 = none), the choice was positive, it was the best.
int32 best_direction
bool positive
bool correct
