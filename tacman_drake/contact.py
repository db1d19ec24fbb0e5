"""Tac-Man's contact mathematics (§III-C, §III-D), pure numpy — no Drake.

A contact set is a (n, 3) array of marker positions with a boolean mask of the markers that are
"in contact" (|ΔN| ≥ ε, eq. contact_point). Markers keep their labels (row-major index), so the
correspondence set K_ij between two contact sets is simply the labels in contact in both.

Conventions: positions p_SM in a pad's sensor frame S have x = ΔN (normal deformation) and y, z
tangential; for the two-pad computations (f_d, Kabsch) both pads are stacked in the gripper frame
G as p_GM = X_GS·p_SM.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

MIN_CONTACT_MARKERS = 8  # Table I: "at least 8 contact points" (more than the 7 of a grid line)
SIM_EPSILON = 0.25e-3  # m: the paper's simulated contact threshold (Table A1), our ε floor


def contact_mask(p_SM: np.ndarray, epsilon: float) -> np.ndarray:
    """Markers in contact: |ΔN| = |p_SM.x| ≥ ε (eq. contact_point)."""
    return np.abs(np.asarray(p_SM)[:, 0]) >= epsilon


def is_non_collinear(points_yz: np.ndarray, tol: float = 1e-4) -> bool:
    """True if the 2-D points span a plane: smallest singular value of the centred set > tol (m)."""
    pts = np.asarray(points_yz, dtype=float)
    if len(pts) < 3:
        return False
    s = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    return bool(s[-1] / np.sqrt(len(pts)) > tol)


def adaptive_epsilon(p_SM: np.ndarray, *, min_markers: int = MIN_CONTACT_MARKERS,
                     fraction: float = 0.5, floor: float = SIM_EPSILON, collinear_tol: float = 1e-4) -> float:
    """The contact threshold ε for one pad (Table I, "adaptive").

    The paper takes ε as the smallest ΔN that still leaves ≥ 8 contact markers. We take
    ΔN₍k₎, the k-th largest |ΔN| (k = ``min_markers``, grown until the k deepest markers are
    non-collinear), and use ``fraction``·ΔN₍k₎, never below ``floor`` (the paper's simulated
    ε = 0.25 mm). The fraction keeps markers whose depth equals ΔN₍k₎ (a flat handle presses a
    whole patch to the same depth) from flickering in and out of the set with noise, while still
    rejecting the shallow transition ring of a round handle (Fig. 5). Raises ValueError when
    fewer than ``min_markers`` markers are pressed deeper than ``floor``.
    """
    dN = np.nan_to_num(np.abs(np.asarray(p_SM)[:, 0]), nan=0.0)  # a missing marker is not pressed
    order = np.argsort(-dN, kind="stable")
    k = min_markers
    # (Growing k past the floor cannot help: the test below then fails whatever k is.)
    while k <= len(dN) and dN[order[k - 1]] >= floor and \
            not is_non_collinear(np.asarray(p_SM)[order[:k], 1:], collinear_tol):
        k += 1
    if k > len(dN) or dN[order[k - 1]] < floor:
        raise ValueError(f"fewer than {min_markers} non-collinear markers pressed deeper than "
                         f"{floor * 1e3:.2f} mm (deepest: {dN.max() * 1e3:.3f} mm)")
    eps = max(floor, fraction * dN[order[k - 1]])
    return float(eps)


def shear(p_SM: np.ndarray, p_SM0: np.ndarray) -> np.ndarray:
    """ΔS per marker: tangential displacement from the no-contact reference C_0 (m)."""
    d = np.asarray(p_SM)[:, 1:] - np.asarray(p_SM0)[:, 1:]
    return np.linalg.norm(d, axis=1)


def f_e(p_SM: np.ndarray, p_SM0: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """(max ΔN, max ΔS) over the contact set (§III-C); (0, 0) for an empty set."""
    if not np.any(mask):
        return 0.0, 0.0
    return float(np.max(np.abs(p_SM[mask, 0]))), float(np.max(shear(p_SM, p_SM0)[mask]))


def f_s(p_SM: np.ndarray, p_SM0: np.ndarray, mask: np.ndarray) -> float:
    """max ΔS/ΔN over the contact set (the no-slip ratio, bounded by δ0); 0 for an empty set."""
    if not np.any(mask):
        return 0.0
    return float(np.max(shear(p_SM, p_SM0)[mask] / np.abs(p_SM[mask, 0])))


def f_d(p_i: np.ndarray, mask_i: np.ndarray, p_1: np.ndarray, mask_1: np.ndarray) -> tuple[float, int]:
    """Mean correspondence distance to C_1 (eq. d) and |K_1i|.

    ``p_i``, ``p_1``: (n, 3) positions (labels aligned), e.g. both pads stacked in G. Returns
    (inf, 0) when no marker is in contact in both sets.
    """
    k = np.asarray(mask_i) & np.asarray(mask_1)
    n = int(np.sum(k))
    if n == 0:
        return float("inf"), 0
    return float(np.mean(np.linalg.norm(p_i[k] - p_1[k], axis=1))), n


@dataclass
class RigidTransform3:
    """A proper rigid transform x ↦ R·x + t (R ∈ SO(3)), numpy only."""

    R: np.ndarray
    t: np.ndarray

    def apply(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(p) @ self.R.T + self.t

    def inverse(self) -> "RigidTransform3":
        return RigidTransform3(self.R.T, -self.R.T @ self.t)

    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t
        return T


def kabsch(u: np.ndarray, v: np.ndarray) -> tuple[RigidTransform3, float]:
    """The rigid T minimising Σ‖T·u_k − v_k‖² (eq. stage2) and the RMS residual (m).

    Uses scipy's ``Rotation.align_vectors`` on the centred sets, which solves the Kabsch/Wahba
    problem with the reflection case handled (det R = +1 always).
    """
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    if u.shape != v.shape or u.ndim != 2 or u.shape[1] != 3:
        raise ValueError(f"kabsch needs two (n, 3) arrays of equal shape, got {u.shape} and {v.shape}")
    if len(u) < 3:
        raise ValueError(f"kabsch needs at least 3 correspondences, got {len(u)}")
    cu, cv = u.mean(axis=0), v.mean(axis=0)
    rot, _ = Rotation.align_vectors(v - cv, u - cu)
    R = rot.as_matrix()
    T = RigidTransform3(R, cv - R @ cu)
    rms = float(np.sqrt(np.mean(np.sum((T.apply(u) - v) ** 2, axis=1))))
    return T, rms


def normal_slopes(p_SM: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(∂ΔN/∂y, ∂ΔN/∂z) of the plane ΔN = a + b·y + c·z fitted to the contact markers (least
    squares, pad frame S): the tilt of the pressed surface relative to the pad, rad.

    Raises ValueError when the contact markers do not span a plane (fewer than 3, or collinear).
    """
    p = np.asarray(p_SM, dtype=float)[np.asarray(mask, dtype=bool)]
    if len(p) < 3 or not is_non_collinear(p[:, 1:]):
        raise ValueError(f"normal_slopes needs >= 3 non-collinear contact markers, got {len(p)}")
    A = np.column_stack([np.ones(len(p)), p[:, 1], p[:, 2]])
    coef, *_ = np.linalg.lstsq(A, p[:, 0], rcond=None)
    return coef[1:]


def tilt_rotation_G(slopes_left, slopes_right) -> np.ndarray:
    """The small rotation (ω_y, ω_z) of the pressed object relative to G, rad, from the change of
    each pad's ΔN slopes (``normal_slopes`` now minus at the reference), both pads averaged.

    The left pad's S is parallel to G; the right pad's S is G turned 180° about z. A rigid
    object turned by ω relative to G displaces its faces along x by ω_y·z − ω_z·y, so the left
    pad reads ∂ΔN/∂z = ω_y, ∂ΔN/∂y = −ω_z and the right pad −ω_y and −ω_z in its own frame.
    """
    bl, cl = np.asarray(slopes_left, dtype=float)
    br, cr = np.asarray(slopes_right, dtype=float)
    return np.array([0.5 * (cl - cr), -0.5 * (bl + br)])


def restoring_transform(p_G_now: np.ndarray, p_G_1: np.ndarray, k: np.ndarray, p_SM=None, p_SM1=None,
                        ) -> RigidTransform3:
    """T with T·p_GM(now) ≈ p_GM(C_1) over the correspondences ``k`` (both pads stacked in G, left
    first): the Kabsch fit (eq. stage2), and, when the per-pad readings ``p_SM`` / ``p_SM1`` (C_i
    and C_1, each (n, 3) in S) are given, its rotation about G's in-plane axes y and z replaced by
    the change of the pads' ΔN planes (:func:`normal_slopes`, :func:`tilt_rotation_G`) and the
    translation re-fitted. Falls back to plain Kabsch when a pad's contact no longer spans a
    plane. The gripper motion that restores C_1 is T⁻¹ (see tacman_drake.controller)."""
    k = np.asarray(k, dtype=bool)
    p_now = np.asarray(p_G_now, dtype=float)[k]
    p_ref = np.asarray(p_G_1, dtype=float)[k]
    T, _ = kabsch(p_now, p_ref)
    R = T.R
    if p_SM is not None:
        try:
            k_pads = np.split(k, 2)
            d = [normal_slopes(m, kk) - normal_slopes(m1, kk) for m, m1, kk in zip(p_SM, p_SM1, k_pads)]
            w_y, w_z = tilt_rotation_G(d[0], d[1])  # the handle's roll relative to G
            rv = Rotation.from_matrix(T.R).as_rotvec()
            rv[1], rv[2] = -w_y, -w_z  # T maps the current contact back: the inverse turn
            R = Rotation.from_rotvec(rv).as_matrix()
        except ValueError:  # a pad's contact no longer spans a plane: plain Kabsch
            pass
    return RigidTransform3(R, p_ref.mean(axis=0) - R @ p_now.mean(axis=0))
