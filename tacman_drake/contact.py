"""Tac-Man's contact mathematics (§III-C, §III-D), pure numpy — no Drake.

A contact set is a (n, 3) array of marker positions with a boolean mask of the markers that are
"in contact" (|ΔN| ≥ ε, eq. contact_point). Markers keep their labels (row-major index), so the
correspondence set K_ij between two contact sets is simply the labels in contact in both.

Conventions: positions p_SM in a pad's sensor frame S have x = ΔN (normal deformation) and y, z
tangential; for the two-pad computations (f_d, Kabsch) both pads are stacked in the gripper frame
G as p_GM = X_GS·p_SM.
"""

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

try:  # scipy's compiled Rotation backend (scipy >= 1.16): the routines Rotation itself calls
    from scipy.spatial.transform import _rotation_cy as _ROT

    _ROT.from_matrix(np.eye(3), assume_valid=True)
except (ImportError, AttributeError, TypeError):  # an older scipy: the public Rotation only
    _ROT = None

MIN_CONTACT_MARKERS = 8  # Table I: "at least 8 contact points" (more than the 7 of a grid line)
SIM_EPSILON = 0.25e-3  # m: the paper's simulated contact threshold (Table A1), our ε floor


# -- numpy's arithmetic without its per-call dispatch ------------------------------------------
# The tactile methods run these on a few dozen markers every tick, where np.mean and
# np.linalg.norm spend most of their time checking arguments: the same ufunc calls, bit for bit.

def mean0(a: np.ndarray) -> np.ndarray:
    """``np.mean(a, axis=0)`` of a float array: numpy's own sum over axis 0 divided by the count."""
    return np.add.reduce(a, axis=0) / a.shape[0]


def row_norms(a: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(a, axis=1)`` of a real float array: numpy's own √(Σ a²) along axis 1."""
    return np.sqrt(np.add.reduce(a * a, axis=1))


# -- rotations: scipy's own arithmetic, without its per-call dispatch ----------------------------
# A scipy Rotation call on one 3×3 matrix costs 0.05–0.5 ms, nearly all of it input checking and
# array-API dispatch around a few dozen flops; the tactile methods make several every tick. The
# functions below call the same compiled routines scipy's Rotation calls (``_ROT``), in the same
# order, so their results are bit-identical to the Rotation expressions they name
# (tests/test_tick_exact.py checks them against scipy); with an older scipy they are those
# expressions.

_ORTHONORMAL_TOL = 5e-13
"""How far (entry-wise) R·Rᵀ may be from I for :func:`_is_plainly_rotation`: half the 1e-12 below
which ``Rotation.from_matrix`` takes a matrix as orthogonal as it is (it orthogonalises others)."""


def _is_plainly_rotation(R: np.ndarray) -> bool:
    """Whether ``Rotation.from_matrix`` would take the 3×3 ``R`` as it is: R·Rᵀ within
    :data:`_ORTHONORMAL_TOL` of I (half scipy's own tolerance, so rounding in how the Gramian is
    computed cannot matter) and det R > 0 (a rotation, not a reflection). NaN: False."""
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    tol = _ORTHONORMAL_TOL
    return (abs(a * a + b * b + c * c - 1.0) <= tol and abs(d * d + e * e + f * f - 1.0) <= tol
            and abs(g * g + h * h + i * i - 1.0) <= tol and abs(a * d + b * e + c * f) <= tol
            and abs(a * g + b * h + c * i) <= tol and abs(d * g + e * h + f * i) <= tol
            and a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) > 0.5)


def _quat(R: np.ndarray) -> np.ndarray:
    """The quaternion ``Rotation.from_matrix(R)`` holds for one 3×3 float matrix (``_ROT`` only):
    the conversion alone when scipy would skip its checks' consequences anyway, else scipy's
    whole path (its determinant error, its orthogonalisation)."""
    return _ROT.from_matrix(R, assume_valid=_is_plainly_rotation(R))


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """``Rotation.from_matrix(R).as_rotvec()`` for one 3×3 float matrix, bit for bit."""
    if _ROT is None:
        return Rotation.from_matrix(R).as_rotvec()
    return _ROT.as_rotvec(_quat(R)[None])[0]


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """``Rotation.from_rotvec(rotvec).as_matrix()`` for one float rotation vector (3,), bit for bit."""
    if _ROT is None:
        return Rotation.from_rotvec(rotvec).as_matrix()
    return _ROT.as_matrix(_ROT.from_rotvec(rotvec)[None])[0]


def align_vectors_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``Rotation.align_vectors(a, b)[0].as_matrix()`` (unweighted) for two (n, 3) float arrays,
    n ≥ 2, bit for bit: the rotation R minimising Σ‖a_k − R·b_k‖². scipy's own steps (its normal
    path: the SVD of Σ a_k·b_kᵀ, the reflection case flipped, the quaternion of U·Vᵀ), without the
    residual it also computes."""
    if _ROT is None or len(a) < 2:
        return Rotation.align_vectors(a, b)[0].as_matrix()
    weights = np.ones(len(a))
    B = np.einsum("ji,jk->ik", weights[:, None] * a, b)
    u, s, vh = np.linalg.svd(B)
    if np.linalg.det(u @ vh) < 0:  # as in Kabsch: a proper rotation, never a reflection
        s[-1] = -s[-1]
        u[:, -1] = -u[:, -1]
    C = np.dot(u, vh)
    if s[1] + s[2] < 1e-16 * s[0]:
        warnings.warn("Optimal rotation is not uniquely or poorly defined for the given sets of vectors.",
                      UserWarning, stacklevel=2)
    return _ROT.as_matrix(_ROT.from_matrix(C, assume_valid=True)[None])[0]  # U·Vᵀ is orthogonal


def contact_mask(p_SM: np.ndarray, epsilon: float) -> np.ndarray:
    """Markers in contact: |ΔN| = |p_SM.x| ≥ ε (eq. contact_point)."""
    return np.abs(np.asarray(p_SM)[:, 0]) >= epsilon


def is_non_collinear(points_yz: np.ndarray, tol: float = 1e-4) -> bool:
    """True if the 2-D points span a plane: smallest singular value of the centred set > tol (m)."""
    pts = np.asarray(points_yz, dtype=float)
    if len(pts) < 3:
        return False
    centred = pts - mean0(pts)
    if centred.shape[1] == 2:
        # The same decision without the SVD where it is plain: s_min² is the smaller eigenvalue of
        # the 2×2 Gram matrix; when that is farther from the threshold n·tol² than a billionth of
        # the matrix's trace (its rounding, and the SVD's, are ~1e-14 of it), both agree.
        (a, b), (_, d) = (centred.T @ centred).tolist()
        low = 0.5 * (a + d) - math.sqrt(0.25 * (a - d) ** 2 + b * b)
        threshold = len(pts) * tol * tol
        margin = 1e-9 * (a + d + threshold)
        if low > threshold + margin:
            return True
        if low < threshold - margin:
            return False
    s = np.linalg.svd(centred, compute_uv=False)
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
    return row_norms(d)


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


def constraint_maxima(p_SM: np.ndarray, p_SM0: np.ndarray, mask: np.ndarray) -> tuple[float, float, float]:
    """(max ΔN, max ΔS, max ΔS/ΔN) over the contact set: :func:`f_e` and :func:`f_s` in one pass
    (the same values; the shear evaluated once). (0, 0, 0) for an empty set."""
    if not mask.any():
        return 0.0, 0.0, 0.0
    dS = shear(p_SM, p_SM0)[mask]
    dN = np.abs(p_SM[mask, 0])
    return float(dN.max()), float(dS.max()), float((dS / dN).max())


def f_d(p_i: np.ndarray, mask_i: np.ndarray, p_1: np.ndarray, mask_1: np.ndarray) -> tuple[float, int]:
    """Mean correspondence distance to C_1 (eq. d) and |K_1i|.

    ``p_i``, ``p_1``: (n, 3) positions (labels aligned), e.g. both pads stacked in G. Returns
    (inf, 0) when no marker is in contact in both sets.
    """
    k = np.asarray(mask_i) & np.asarray(mask_1)
    n = int(np.sum(k))
    if n == 0:
        return float("inf"), 0
    return float(mean0(row_norms(p_i[k] - p_1[k]))), n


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


def _kabsch_rotation(u: np.ndarray, v: np.ndarray):
    """(R, centroid of u, centroid of v) of :func:`kabsch` (inputs checked there), no residual."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    if u.shape != v.shape or u.ndim != 2 or u.shape[1] != 3:
        raise ValueError(f"kabsch needs two (n, 3) arrays of equal shape, got {u.shape} and {v.shape}")
    if len(u) < 3:
        raise ValueError(f"kabsch needs at least 3 correspondences, got {len(u)}")
    cu, cv = mean0(u), mean0(v)
    return align_vectors_matrix(v - cv, u - cu), cu, cv


def kabsch(u: np.ndarray, v: np.ndarray) -> tuple[RigidTransform3, float]:
    """The rigid T minimising Σ‖T·u_k − v_k‖² (eq. stage2) and the RMS residual (m).

    Uses scipy's ``Rotation.align_vectors`` on the centred sets (:func:`align_vectors_matrix`),
    which solves the Kabsch/Wahba problem with the reflection case handled (det R = +1 always).
    """
    R, cu, cv = _kabsch_rotation(u, v)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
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
    A = np.ones((len(p), 3))  # [1, y, z] per marker (np.column_stack's array, built in place)
    A[:, 1:] = p[:, 1:]
    coef, *_ = np.linalg.lstsq(A, p[:, 0], rcond=None)
    return coef[1:]


_REFERENCE_SLOPES: dict = {}
""":func:`_reference_slopes`' memo: (shape, bytes of p_SM, bytes of mask) → slopes or the error."""
_REFERENCE_SLOPES_SIZE = 64  # entries before the memo is emptied (a new reference, a new mask)


def _reference_slopes(p_SM: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """:func:`normal_slopes` of a reference reading (C_1: the same array tick after tick, and a
    contact set that changes now and then), memoised on the exact inputs' bytes: the same value
    (a copy), or the same ValueError."""
    p = np.asarray(p_SM, dtype=float)
    m = np.asarray(mask, dtype=bool)
    key = (p.shape, p.tobytes(), m.tobytes())
    hit = _REFERENCE_SLOPES.get(key)
    if hit is None:
        try:
            hit = normal_slopes(p, m)
        except ValueError as e:
            hit = str(e)
        if len(_REFERENCE_SLOPES) >= _REFERENCE_SLOPES_SIZE:
            _REFERENCE_SLOPES.clear()
        _REFERENCE_SLOPES[key] = hit
    if isinstance(hit, str):
        raise ValueError(hit)
    return hit.copy()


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
    R, c_now, c_ref = _kabsch_rotation(p_now, p_ref)
    if p_SM is not None:
        try:
            if len(k) % 2:  # (as np.split(k, 2) would)
                raise ValueError("array split does not result in an equal division")
            k_pads = (k[: len(k) // 2], k[len(k) // 2:])
            # (C_1's slopes are memoised: the reference and, mostly, its contact set stay the same)
            d = [normal_slopes(m, kk) - _reference_slopes(m1, kk) for m, m1, kk in zip(p_SM, p_SM1, k_pads)]
            w_y, w_z = tilt_rotation_G(d[0], d[1])  # the handle's roll relative to G
            rv = matrix_to_rotvec(R)
            rv[1], rv[2] = -w_y, -w_z  # T maps the current contact back: the inverse turn
            R = rotvec_to_matrix(rv)
        except ValueError:  # a pad's contact no longer spans a plane: plain Kabsch
            pass
    return RigidTransform3(R, c_ref - R @ c_now)
