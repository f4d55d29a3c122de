# Knowledge a robot shares with robots in communication range (SPEC 4.2 d, 4.3 e).
# Published on /robot_<id>/outbox/knowledge; the radio republishes it on
# /robot_<j>/inbox/knowledge of every robot j within range.

std_msgs/Header header
# Step at which the sender published it.
uint32 step
# Step at which the radio delivers it (set by the radio; 0 in an outbox message).
uint32 delivery_step
# Sender robot id; must match the outbox topic's namespace or the radio rejects it.
int32 sender_id
# Per-sender sequence number within the step (0, 1, ...), for a stable order.
uint32 seq
# Sender's expertness E at send time.
float64 expertness
# Sender's personal best position (frame "map", px) and its fitness (PSO p, SPEC 4.1).
geometry_msgs/Point personal_best
float64 personal_best_fitness
# Mask cells shared (CAEPSO only; empty for PSO/AEPSO). A less expert sender shares only
# observation cells.
MaskCell[] cells
