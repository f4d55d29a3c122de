# A robot announcing itself to the world, on /robot_<id>/join, until its first observation.
std_msgs/Header header
int32 robot_id
# Controller name: random, linear, pso, aepso or caepso.
string controller
# Robot type it declares (-1: let the world assign it from the scenario).
int32 robot_type
# This robot node's own name for itself, new at every start (host, process id, start time, node
# count). A second instance with the id of a live one is refused (the run goes on); an instance
# with the id of one that left or whose process is gone takes its place (a restart).
string instance
# What determines this robot's decisions, as name=value lines: controller and every controller
# parameter (no seed: the world hands each robot its own). The world compares the names it also
# has (robots = swarm_size and every WorldConfig field of the same name: size, area_size,
# max_steps, ...) with its own and refuses a join that differs.
string[] parameters
# sha256 (hex) of the parameters above and of the knowledge file's content ("" if none): a world
# given robot_config_key refuses a robot whose key differs (other controller parameters or knowledge).
string config_key
# True when this instance leaves (SIGINT, SIGTERM or a normal exit): the world marks the robot lost
# at once instead of waiting out its deadlines, and a robot started later with its id rejoins.
bool leaving
