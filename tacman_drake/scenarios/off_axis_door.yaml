# An off-axis door (Fig. 8a): the hinge is set 0.10 m in from the door's left edge, so the
# handle at the front centre turns on a 0.10 m radius and the door's left part swings back.
name: off_axis_door
object:
  kind: off_axis_door
