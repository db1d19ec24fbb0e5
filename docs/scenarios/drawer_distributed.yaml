# The drawer with the distributed (segmented) gel pad: README "The gel fingertip", issue 13.
name: drawer_distributed
object:
  kind: drawer
gripper:
  gel:
    shear_model: distributed
