# A robot announcing itself to the world, on /robot_<id>/join, until its first observation.
std_msgs/Header header
int32 robot_id
# Controller name: random, linear, pso, aepso or caepso.
string controller
# Robot type it declares (-1: let the world assign it from the scenario).
int32 robot_type
# This robot node's own name for itself, new at every start (host, process id, start time, node
# count): two robots started with one id send different instances, and the world refuses the one
# that is not the robot it runs with, and ends the run as failed if both stay.
string instance
# What determines this robot's decisions, as name=value lines: seed, controller and every
# controller parameter. The world compares the names it also has (seed, robots = swarm_size and
# every WorldConfig field of the same name: size, area_size, max_steps, ...) with its own and
# refuses a join that differs.
string[] parameters
# sha256 (hex) of the parameters above and of the knowledge file's content ("" if none): a world
# given robot_config_key refuses a robot whose key differs (other controller parameters or knowledge).
string config_key
