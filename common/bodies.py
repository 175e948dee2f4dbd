"""The sizes of bodies that every layer agrees on (the simulator draws them, the planner and the
executive keep clear of them)."""

# Radius of the disc a person's body covers on the floor: 0.5 m across the shoulders.
PERSON_RADIUS_M = 0.25
