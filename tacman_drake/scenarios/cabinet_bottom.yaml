# A door hinged on its bottom edge (an oven door, axis along -y), same front and handle as the
# drawer; its own weight closes it, so the pull must hold a load.
name: cabinet_bottom
object:
  kind: cabinet_bottom
