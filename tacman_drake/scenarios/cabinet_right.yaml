# A cabinet door hinged on its right (-y) edge, same front and handle as the drawer.
name: cabinet_right
object:
  kind: cabinet_right
