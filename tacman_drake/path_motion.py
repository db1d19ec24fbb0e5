"""The local geometry of a handle's path from two of its poses: pure numpy, no Drake.

The servo (tacman_drake.servo) measures where the handle's grasp frame H is (X_WG*, from
proprioception and touch) at every frame. From two such poses, X_WH_a earlier and X_WH_b later,
it takes two things that do not depend on how fast the handle moved between them:

* :func:`chord_direction_mid`: the direction of the chord p_b − p_a, expressed in H at the
  *middle* of the rotation between the two poses. On a circular arc (a revolute joint) the
  chord is parallel to the tangent at the arc's midpoint, and the tangent expressed in a frame
  that turns with the handle is the same everywhere on the arc: the direction of motion in the
  handle's frame, without the lag of half the turn that the chord taken in the newer frame has.
  On a straight line it is the line's direction.
* :func:`path_curvature`: the rotation per distance travelled, κ = θ·n / |p_b − p_a| (rad/m,
  axis n in W). A gripper that turns at κ·v while it translates at v along the tangent stays
  on the arc; the rate of a handle that starts and stops does not change κ.

Both are exact for a rigid body on a circular arc (a hinge, any radius) and on a line; for a
general path they are the chord's values, with an error of the order of the path's change of
curvature over the chord.
"""

import numpy as np

from tacman_drake import contact


def _chord(X_WH_a: np.ndarray, X_WH_b: np.ndarray):
    """(d_W, |d_W| in m, R_WH at a, the rotation a → b as a rotation vector in H at a)."""
    d_W = X_WH_b[:3, 3] - X_WH_a[:3, 3]
    R_a = X_WH_a[:3, :3]
    return d_W, float(np.sqrt(d_W @ d_W)), R_a, contact.matrix_to_rotvec(R_a.T @ X_WH_b[:3, :3])


def chord_direction_mid(X_WH_a: np.ndarray, X_WH_b: np.ndarray) -> np.ndarray:
    """The unit direction of the chord p_b − p_a (4×4 poses X_WH at a then b) in the frame H
    midway between the two orientations (the geodesic midpoint R_a·exp(½·log(R_aᵀR_b))); zeros
    if the two positions coincide."""
    d_W, distance, R_a, turn_a = _chord(X_WH_a, X_WH_b)
    if distance == 0.0:
        return np.zeros(3)
    R_mid = R_a @ contact.rotvec_to_matrix(0.5 * turn_a)
    return R_mid.T @ (d_W / distance)


def path_curvature(X_WH_a: np.ndarray, X_WH_b: np.ndarray) -> np.ndarray:
    """κ_W, the rotation from a to b per distance travelled (rad/m, as a vector along the
    rotation's axis in W); raises ValueError if the two positions coincide."""
    d_W, distance, R_a, turn_a = _chord(X_WH_a, X_WH_b)
    if distance == 0.0:
        raise ValueError("path_curvature: the two poses are at the same position")
    return R_a @ turn_a / distance
