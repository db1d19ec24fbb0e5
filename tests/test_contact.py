"""Pure contact math (tacman_drake.contact) against exact, hand-built answers."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacman_drake import contact
from tacman_drake.gripper import GelParams

GRID = GelParams().marker_positions()  # (49, 3), x = 0


def _two_pads_in_G(q=0.01):
    """Both pads' rest markers stacked in G (left at +x, right turned π about z at −x)."""
    left = GRID + [q, 0, 0]
    right = GRID * [-1, -1, 1] + [-q, 0, 0]
    return np.vstack([left, right])


def test_kabsch_returns_the_inverse_of_a_known_deviation():
    C1 = _two_pads_in_G() + [0, 0, 0.001]
    C1[:, 0] += np.r_[np.full(49, 1e-3), np.full(49, -1e-3)]  # pressed markers
    D = contact.RigidTransform3(Rotation.from_rotvec([0.02, -0.05, 0.08]).as_matrix(),
                                np.array([4e-4, -2e-4, 1e-3]))
    T, rms = contact.kabsch(D.apply(C1), C1)
    np.testing.assert_allclose(T.matrix(), D.inverse().matrix(), atol=1e-9)
    assert rms < 1e-12


def test_kabsch_on_one_planar_pad_is_exact():
    D = contact.RigidTransform3(Rotation.from_rotvec([0.0, 0.0, 0.1]).as_matrix(), np.array([1e-3, 2e-3, 0]))
    T, _ = contact.kabsch(D.apply(GRID), GRID)
    np.testing.assert_allclose(T.matrix(), D.inverse().matrix(), atol=1e-9)


def test_kabsch_never_returns_a_reflection():
    # v is the mirror image of u: the unconstrained least-squares map is a reflection.
    rng = np.random.default_rng(3)
    u = rng.normal(size=(20, 3)) * 0.01
    v = u * [-1, 1, 1]
    T, rms = contact.kabsch(u, v)
    assert np.linalg.det(T.R) == pytest.approx(1.0)
    assert rms > 1e-3  # no proper rotation maps a chiral set onto its mirror image


def test_kabsch_rejects_bad_input():
    with pytest.raises(ValueError, match="equal shape"):
        contact.kabsch(np.zeros((5, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        contact.kabsch(np.zeros((2, 3)), np.zeros((2, 3)))


def test_f_e_and_f_s_on_a_hand_built_contact():
    p0 = GRID.copy()
    p = GRID.copy()
    mask = np.zeros(49, bool)
    mask[[10, 11, 12, 17, 18, 19, 24, 25]] = True
    p[mask, 0] = 1.0e-3
    p[mask, 1] += 0.3e-3
    p[mask, 2] += 0.4e-3  # ΔS = 0.5 mm
    p[10, 0] = 1.6e-3  # deepest marker
    dN, dS = contact.f_e(p, p0, mask)
    assert dN == pytest.approx(1.6e-3)
    assert dS == pytest.approx(0.5e-3)
    assert contact.f_s(p, p0, mask) == pytest.approx(0.5)  # max ΔS/ΔN is at ΔN = 1 mm
    assert contact.f_e(p, p0, np.zeros(49, bool)) == (0.0, 0.0)


def test_f_d_is_the_mean_correspondence_distance():
    p1 = _two_pads_in_G()
    mask1 = np.zeros(98, bool)
    mask1[:60] = True
    p = p1.copy()
    p[:30] += [0, 0.2e-3, 0]  # half of the common set moved 0.2 mm, the other half 0.4 mm
    p[30:60] += [0, 0, 0.4e-3]
    mask = np.zeros(98, bool)
    mask[:60] = True
    mask[0] = False  # one marker left the contact: K_1i has 59 pairs
    fd, n = contact.f_d(p, mask, p1, mask1)
    assert n == 59
    assert fd == pytest.approx((29 * 0.2e-3 + 30 * 0.4e-3) / 59)
    assert contact.f_d(p, np.zeros(98, bool), p1, mask1) == (float("inf"), 0)


@pytest.mark.parametrize("seed", range(25))
def test_adaptive_epsilon_keeps_eight_non_collinear_markers(seed):
    rng = np.random.default_rng(seed)
    p = GRID.copy()
    # A random smooth indentation: a bar of random orientation and width, plus noise.
    angle, width, depth = rng.uniform(0, np.pi), rng.uniform(0.003, 0.02), rng.uniform(0.4e-3, 1.8e-3)
    n = np.array([np.cos(angle), np.sin(angle)])
    dist = np.abs(GRID[:, 1:] @ n - rng.uniform(-0.004, 0.004))
    p[:, 0] = np.clip(depth * (1 - (dist / width) ** 2), 0, None) + rng.normal(0, 2e-5, 49).clip(0)
    if np.sum(p[:, 0] >= 0.25e-3) < 8:
        with pytest.raises(ValueError, match="fewer than 8"):
            contact.adaptive_epsilon(p)
        return
    eps = contact.adaptive_epsilon(p)
    mask = contact.contact_mask(p, eps)
    assert mask.sum() >= 8
    assert contact.is_non_collinear(p[mask, 1:])
    assert eps >= 0.25e-3


def test_adaptive_epsilon_steps_past_a_collinear_line():
    # The 7 deepest markers form one grid row; the 8th deepest sits on the next row.
    p = GRID.copy()
    p[21:28, 0] = 1.0e-3  # row 3
    p[14, 0] = 0.8e-3  # row 2, col 0
    p[28:35, 0] = 0.3e-3
    eps = contact.adaptive_epsilon(p)
    assert eps == pytest.approx(0.4e-3)  # 0.5 × ΔN₍₈₎ = 0.5 × 0.8 mm
    mask = contact.contact_mask(p, eps)
    assert mask.sum() == 8 and contact.is_non_collinear(p[mask, 1:])


def test_adaptive_epsilon_refuses_a_light_touch():
    p = GRID.copy()
    p[:5, 0] = 1e-3
    with pytest.raises(ValueError, match="fewer than 8"):
        contact.adaptive_epsilon(p)


def _grid(n=7, pitch=3e-3):
    c = (np.arange(n) - (n - 1) / 2) * pitch
    y, z = np.meshgrid(c, c, indexing="ij")
    return y.ravel(), z.ravel()


def test_normal_slopes_recover_a_plane():
    y, z = _grid()
    p = np.column_stack([1e-3 + 0.02 * y - 0.03 * z, y, z])
    np.testing.assert_allclose(contact.normal_slopes(p, np.ones(len(p), bool)), [0.02, -0.03],
                               atol=1e-12)
    with pytest.raises(ValueError, match="non-collinear"):
        contact.normal_slopes(p, np.arange(len(p)) < 7)  # one grid row: a line


def test_tilt_rotation_of_a_rigid_turn_seen_by_both_pads():
    # A rigid object turned by ω = (0, ω_y, ω_z) relative to G moves its faces along G x by
    # ω_y·z − ω_z·y; the left pad (S ∥ G) and the right pad (S = G turned 180° about z) read
    # that as changes of their ΔN planes.
    w_y, w_z = 0.012, -0.007
    y, z = _grid()
    dx_left = w_y * z - w_z * y                      # at the left face, G coordinates = S
    y_G_right = -y                                   # right pad: y_S = −y_G, z_S = z_G
    dx_right = w_y * z - w_z * y_G_right
    left = np.column_stack([1e-3 + dx_left, y, z])
    right = np.column_stack([1e-3 - dx_right, y, z])  # its ΔN grows as the face moves to −x
    ones = np.ones(len(y), bool)
    est = contact.tilt_rotation_G(contact.normal_slopes(left, ones), contact.normal_slopes(right, ones))
    np.testing.assert_allclose(est, [w_y, w_z], atol=1e-12)


def test_missing_markers_are_in_no_contact_set_and_do_not_break_epsilon():
    from tacman_drake.tactile import contact_constraints

    rest = GelParams().marker_positions()
    p = rest.copy()
    p[np.abs(rest[:, 2]) <= 0.0061, 0] = 1.0e-3  # a flat bar on the middle five rows
    q = p.copy()
    q[[8, 10, 17]] = np.nan  # three pressed markers (rows 1-2) lost by the tracker
    assert contact.adaptive_epsilon(q) == pytest.approx(contact.adaptive_epsilon(p))
    r0 = rest.copy()
    r0[24] = np.nan  # and one missing in C_0
    masks, dN, dS, fs = contact_constraints([q, p], [r0, rest], 0.5e-3)
    assert masks[0].sum() == 35 - 4 and masks[1].sum() == 35
    assert dN == pytest.approx(1e-3) and dS == 0 and fs == 0
