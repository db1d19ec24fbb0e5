# The drawer with the layer marker field (the rigid pad's physics, the markers read as the bonded
# layer's surface under the simulated contact): docs/gel.md "A third readout", issue 21.
name: drawer_layer
object:
  kind: drawer
gripper:
  gel:
    marker_field: layer
