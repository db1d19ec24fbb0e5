# A cabinet door hinged on its left (+y) edge, same front and handle as the drawer.
name: cabinet_left
object:
  kind: cabinet_left
