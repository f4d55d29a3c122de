# Help request and its acknowledgement (SPEC 4.2 e). Published on /robot_<id>/outbox/help and
# republished by the radio on /robot_<j>/inbox/help of robots in range.

uint8 REQUEST=0
uint8 ACK=1

std_msgs/Header header
# Step at which the sender published it; delivery_step is set by the radio.
uint32 step
uint32 delivery_step
# REQUEST or ACK.
uint8 kind
# Robot that published this copy (origin or a forwarder); must match the outbox topic.
int32 sender_id
# Per-sender sequence number within the step.
uint32 seq
# The request's identity: origin robot id and the origin's own request counter.
int32 origin_id
uint32 request_seq
# For ACK: the robot that will help; -1 in a REQUEST.
int32 helper_id
# Area where help is needed (row, col in 0..grid-1) and the survivor's position (frame "map", px).
int32 area_row
int32 area_col
geometry_msgs/Point target
# Survivor type needed to rescue (-1: any).
int32 survivor_type
# Step by which help is useless (the survivor's elimination step as the origin knows it).
uint32 deadline_step
# Times this request has been forwarded so far (0 from the origin; forwarded while hops <
# help_max_hops, 3 by default).
uint8 hops
