# Static description of a run, published once on /world/description (transient local).

std_msgs/Header header
# Run seed that placed everything.
uint32 seed
# Map size (px) and area size (px); the grid has rows x cols areas.
uint32 width
uint32 height
uint32 area_size
uint32 grid_rows
uint32 grid_cols
# Noise mode: illusion, illusion-recomputed, relational, random or none.
string noise_mode
# Scenario: homogeneous or heterogeneous.
string scenario
# Maximum steps of the run.
uint32 max_steps
# Communication range R_c (px) and detection radius (px).
float64 comm_range
float64 detection_radius
# Robots: ids, types and initial positions (same order).
int32[] robot_ids
int32[] robot_types
geometry_msgs/Point[] robot_start
# Obstacles (integer pixels), index = obstacle id.
geometry_msgs/Point[] obstacles
# Parameters of the world as "name=value" lines, for provenance.
string[] parameters
