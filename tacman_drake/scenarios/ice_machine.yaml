# An ice machine's lid (Fig. 9a): it slides out towards the robot (prismatic) and tilts its
# bottom edge up towards the robot (revolute about its top edge) at once, the two joints coupled
# (6 rad per m of slide): the handle near the bottom edge moves back and curves upwards while
# pitching. The preliminary direction is "straight back".
name: ice_machine
object:
  kind: ice_machine
