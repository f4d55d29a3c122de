# A robot's choice of a new area among the 8 near neighbours (for the a/b/c tables, SPEC 4.4).

# Area the robot chose from: row, col in 0..grid-1 (grid = size / area_size, WorldDescription).
int32 from_row
int32 from_col
# Chosen near direction 1..8 (clockwise from north-west, SPEC 1.3); 0 = none chosen.
uint8 direction
# True when the chosen area had a positive perceived credit.
bool positive
