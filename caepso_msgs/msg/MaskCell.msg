# One cell of a robot's area mask (CAEPSO, SPEC 4.3): the mask has grid x grid cells, grid =
# size / area_size (WorldDescription).

# Flags of a mask cell: where the value came from.
uint8 INITIAL=0
uint8 SELF_OBSERVATION=1
uint8 SELF_SPECULATION=2
uint8 NEIGHBOR_OBSERVATION=3
uint8 NEIGHBOR_SPECULATION=4

# Area index, row-major: row * grid + col, in 0..grid*grid-1. Row 0 is the top of the map
# (y = 0..area_size-1 px).
uint16 index
# Credit the robot believes the area has (survivor count, corrupted by noise), >= 0.
float64 value
# One of the flag constants above.
uint8 flag
