# The left-hinged door with the paper's fixed preliminary direction r (no direction adaptation):
# Tac-Man exactly as §III states it. Slower than the default (which blends r towards the
# travelled direction after each cycle), but it opens the door.
name: cabinet_left_fixed_r
object:
  kind: cabinet_left
run:
  simulation_time: 120.0
controller:
  direction_adaptation: 0.0
