# What the world tells one robot at the start of a step (SPEC 2.5). Published on
# /robot_<id>/observation. The robot decides once per observation.

# stamp: sim time of this step; frame_id: "map".
std_msgs/Header header
# Simulation step this observation belongs to (0 = first decision after the noise warm-up).
uint32 step
# Robot this observation is for, >= 0.
int32 robot_id
# Robot type: which survivors it can rescue (heterogeneous scenario), >= 0.
int32 robot_type
# Position in frame "map", px; z = 0.
geometry_msgs/Point position
# Velocity the world applied in the last step, px/step; z = 0.
geometry_msgs/Vector3 velocity
# Area the robot is in: row = floor(y / area_size), col = floor(x / area_size), both 0..grid-1.
int32 area_row
int32 area_col
# The 5 x 5 perception window centred on the robot's area (near and far layers, SPEC 1.3),
# row-major over d_row = -2..2, d_col = -2..2 (index 12 is the current area).
# Noisy area credit (survivor count corrupted by the noise mode), >= 0; -1 for off-map areas.
float64[25] window_credit
# Obstacle share of the area: obstacles / area_size^2, in 0..1; -1 off-map. Obstacles are public
# static map facts (docs/SPEC.md 2.6, the information boundary).
float64[25] window_obstacle_share
# Nothing else about an area reaches a robot: no elimination time, no robot count, no survivor
# count (SPEC 2.6). What the robot knows of survivors comes from its detections and its peers.
# Survivors (alive, not yet rescued) and obstacles within the detection radius, each with what
# the robot perceives of it (a survivor's type and elimination step included).
Detection[] detections
# True when the robot's last move was blocked by an obstacle (it stayed, punished).
bool collided
# Ids of the survivors this robot rescued in the last step.
int32[] rescued_ids
# How many inbox messages (knowledge + help) the radio delivers for this step. In lockstep the
# robot waits for exactly this many messages stamped with delivery_step == step before it decides,
# so DDS delivery order never changes a result.
uint32 inbox_count
# The full noisy credit map (grid x grid areas, grid = size / area_size of WorldDescription),
# row-major; sent only in the step-0 observation (SPEC 2.5), empty otherwise.
float64[] initial_map
# True in the last observation of a run: the robot must not answer and may exit.
bool done
# This robot's own random-stream seed, derived one way (sha256) from (run seed, robot id) by
# caepso_common.rng.robot_seed: the robot builds its controller with it when a run starts for it
# (step 0, a rejoin, or a seed it has not seen). The run seed itself, from which the world's
# survivors could be rebuilt, never reaches a robot (SPEC 2.6).
uint64 rng_seed
# Steps of the run under way (its max_steps): the robot builds its controller with it when a run
# starts for it (Eq. 2's maxiter), so that a mission of another length (RunMission) needs no
# restarted robot; 0: the robot's own max_steps parameter.
uint32 run_steps
