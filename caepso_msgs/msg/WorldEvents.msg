# The events of one step (published only when there is at least one).
std_msgs/Header header
uint32 step
WorldEvent[] events
