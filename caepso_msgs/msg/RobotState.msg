# What a person watches of one robot, on /robot_<id>/state (every step it decides).
std_msgs/Header header
uint32 step
int32 robot_id
string controller
# RobotCommand behaviour constant.
uint8 behaviour
int32 target_row
int32 target_col
float64 expertness
float64 total_reward
float64 total_punishment
# Mask cells flagged as observations (self + neighbour).
uint32 observed_cells
# Messages this robot sent, received and dropped as malformed or hostile.
uint32 sent
uint32 received
uint32 rejected
