# The full noisy area-credit map (what the noise makes of the true credits).
# Published on /world/area_credits every publish_period steps.

std_msgs/Header header
uint32 step
uint32 rows
uint32 cols
# Noisy credit per area, row-major (rows * cols values), >= 0.
float64[] credit
# Steps left until the last alive survivor of each area is eliminated, 0 if none.
int32[] elimination
