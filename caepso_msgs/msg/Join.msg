# A robot announcing itself to the world, on /robot_<id>/join, until its first observation.
std_msgs/Header header
int32 robot_id
# Controller name: random, linear, pso, aepso or caepso.
string controller
# Robot type it declares (-1: let the world assign it from the scenario).
int32 robot_type
