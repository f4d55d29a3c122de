# Counters of the radio (cumulative since the run started), on /radio/stats.
std_msgs/Header header
uint32 step
# Copies delivered to inboxes.
uint64 delivered
# Copies not delivered because the receiver was out of range.
uint64 out_of_range
# Copies lost by the simulated loss probability.
uint64 lost
# Messages rejected: claimed sender differs from the outbox, malformed, or stale step.
uint64 rejected_spoofed
uint64 rejected_malformed
uint64 rejected_stale
