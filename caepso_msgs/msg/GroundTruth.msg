# True state of the survivors and true area credits. Published on /world/ground_truth
# (transient local, depth 1) at the start and whenever a survivor is rescued or eliminated.
# For monitors and bags only: robots never subscribe to it.

std_msgs/Header header
uint32 step
SurvivorState[] survivors
# True credit of every area (alive, unrescued survivors), row-major, grid x grid values.
float64[] true_credit
