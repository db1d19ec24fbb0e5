"""The tactile methods' per-tick shortcuts give, bit for bit, what they stand in for.

The contact maths calls scipy's compiled Rotation routines directly (``contact.matrix_to_rotvec``,
``rotvec_to_matrix``, ``align_vectors_matrix``), memoises C_1's plane fit and decides
collinearity without the SVD where the decision is plain; the servo shifts its rings in place,
clips and measures scalars without numpy's dispatch; a method carries its state object over to
the next update (``StateCodec.settle``, ``TactileMethod._load``). Each is checked here against
the expression it replaces, on random data and on a method's real state, with exact equality
(``tobytes``: NaN payloads and signed zeros included).
"""

import math
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacman_drake import contact
from tacman_drake.gripper import GelParams

GRID = GelParams().marker_positions()  # (49, 3), x = 0
RNG_SEEDS = range(3)


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _rotations(rng, n):
    """Rotation matrices of every size of angle, some products of two (rounding in their
    orthogonality), some perturbed past scipy's orthogonality tolerance."""
    out = []
    for k in range(n):
        R = Rotation.from_rotvec(rng.normal(size=3) * 10 ** rng.uniform(-8, 0.5)).as_matrix()
        if k % 3 == 1:
            R = R @ Rotation.from_rotvec(rng.normal(size=3)).as_matrix().T
        elif k % 3 == 2:
            R = R + rng.normal(size=(3, 3)) * 10 ** rng.uniform(-14, -6)
        out.append(R)
    return out + [np.eye(3), np.diag([1.0, -1.0, -1.0])]


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_rotation_shortcuts_are_scipys_rotation_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for R in _rotations(rng, 300):
        assert _same(contact.matrix_to_rotvec(R), Rotation.from_matrix(R).as_rotvec())
        rv = Rotation.from_matrix(R).as_rotvec() * rng.uniform(0.0, 1.2)
        assert _same(contact.rotvec_to_matrix(rv), Rotation.from_rotvec(rv).as_matrix())
    for rv in ([0.0, 0.0, 0.0], [1e-9, 0.0, 0.0], [0.0, 0.0, np.pi]):
        rv = np.array(rv)
        assert _same(contact.rotvec_to_matrix(rv), Rotation.from_rotvec(rv).as_matrix())
    with pytest.raises(ValueError, match="Non-positive determinant"):  # as scipy: no reflection
        contact.matrix_to_rotvec(np.diag([1.0, 1.0, -1.0]))


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_align_vectors_matrix_is_scipys_align_vectors_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for k in range(300):
        n = int(rng.integers(2, 99))
        b = rng.normal(size=(n, 3)) * 10 ** rng.uniform(-4, 0)
        R = Rotation.from_rotvec(rng.normal(size=3) * 10 ** rng.uniform(-6, 0.5)).as_matrix()
        a = b @ R.T + rng.normal(size=(n, 3)) * 10 ** rng.uniform(-9, -3)
        if k % 10 == 0:
            a = b * [-1, 1, 1]  # a mirror image: the reflection case
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert _same(contact.align_vectors_matrix(a, b), Rotation.align_vectors(a, b)[0].as_matrix())


def _reference_restoring_transform(p_G_now, p_G_1, k, p_SM=None, p_SM1=None):
    """contact.restoring_transform as written with scipy's Rotation (before the shortcuts)."""
    p_now, p_ref = p_G_now[k], p_G_1[k]
    cu, cv = p_now.mean(axis=0), p_ref.mean(axis=0)
    R = Rotation.align_vectors(p_ref - cv, p_now - cu)[0].as_matrix()
    if p_SM is not None:
        try:
            k_pads = np.split(k, 2)
            d = [contact.normal_slopes(m, kk) - contact.normal_slopes(m1, kk)
                 for m, m1, kk in zip(p_SM, p_SM1, k_pads)]
            w_y, w_z = contact.tilt_rotation_G(d[0], d[1])
            rv = Rotation.from_matrix(R).as_rotvec()
            rv[1], rv[2] = -w_y, -w_z
            R = Rotation.from_rotvec(rv).as_matrix()
        except ValueError:
            pass
    return R, p_ref.mean(axis=0) - R @ p_now.mean(axis=0)


def _two_pads(rng, q=0.01):
    """Both pads' readings (S) pressed by a tilted plane, and the stacked markers in G."""
    pads = []
    for _ in range(2):
        p = GRID.copy()
        p[:, 0] = 1e-3 + p[:, 1] * rng.normal(0, 0.02) + p[:, 2] * rng.normal(0, 0.02)
        p += rng.normal(size=p.shape) * 2e-5
        pads.append(p)
    p_G = np.vstack([pads[0] + [q, 0, 0], pads[1] * [-1, -1, 1] + [-q, 0, 0]])
    return pads, p_G


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_restoring_transform_is_the_rotation_written_with_scipy(seed):
    rng = np.random.default_rng(seed)
    pads1, p_G1 = _two_pads(rng)
    for it in range(40):
        pads, _ = _two_pads(rng)
        D = Rotation.from_rotvec(rng.normal(size=3) * 0.02).as_matrix()
        p_G = p_G1 @ D.T + rng.normal(size=3) * 1e-3 + rng.normal(size=p_G1.shape) * 1e-5
        k = rng.random(98) < 0.8
        if it % 8 == 0:
            k[:49] = False  # the left pad's contact spans no plane: plain Kabsch
            k[[3, 10, 17]] = True
        for tilt in (False, True):
            args = (pads, pads1) if tilt else ()
            T = contact.restoring_transform(p_G, p_G1, k, *args)
            T_again = contact.restoring_transform(p_G, p_G1, k, *args)  # C_1's slopes memoised
            R, t = _reference_restoring_transform(p_G, p_G1, k, *args)
            assert _same(T.R, R) and _same(T.t, t) and _same(T_again.R, R) and _same(T_again.t, t)


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_collinearity_decision_is_the_svds(seed):
    rng = np.random.default_rng(seed)

    def by_svd(p, tol):
        pts = np.asarray(p, dtype=float)
        if len(pts) < 3:
            return False
        s = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        return bool(s[-1] / np.sqrt(len(pts)) > tol)

    for k in range(3000):
        n = int(rng.integers(1, 60))
        t = rng.normal(size=n) * 1e-2
        if k % 3 == 0:  # a line with a spread across it near the threshold tol = 1e-4 m
            w = rng.choice([-1.0, 1.0], n) * 1e-4 * rng.uniform(0.9, 1.1)
        elif k % 3 == 1:
            w = rng.normal(size=n) * 10 ** rng.uniform(-9, -2)
        else:
            w = np.zeros(n)
        ang = rng.uniform(0, np.pi)
        p = np.c_[t * np.cos(ang) - w * np.sin(ang), t * np.sin(ang) + w * np.cos(ang)]
        for tol in (1e-4, 0.0):
            assert contact.is_non_collinear(p, tol) == by_svd(p, tol)


def test_mean0_and_row_norms_are_numpys():
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 7, 8, 9, 35, 49, 98, 200):
        a = rng.normal(size=(n, 3)) * 10 ** rng.uniform(-6, 1)
        a[rng.random(a.shape) < 0.02] = -0.0
        assert _same(contact.mean0(a), np.mean(a, axis=0))
        assert _same(contact.mean0(a[:, 0].copy()), np.mean(a[:, 0]))
        assert _same(contact.row_norms(a), np.linalg.norm(a, axis=1))
        assert _same(contact.row_norms(a[:, 1:]), np.linalg.norm(a[:, 1:], axis=1))


def test_constraint_maxima_are_f_e_and_f_s():
    rng = np.random.default_rng(4)
    for _ in range(200):
        p0 = GRID.copy()
        p = GRID + rng.normal(size=GRID.shape) * 1e-4
        p[rng.random(49) < 0.05] = np.nan
        mask = rng.random(49) < 0.6
        both = contact.constraint_maxima(p, p0, mask)
        assert all(type(x) is float for x in both)
        assert _same(both, contact.f_e(p, p0, mask) + (contact.f_s(p, p0, mask),))
    assert contact.constraint_maxima(GRID, GRID, np.zeros(49, bool)) == (0.0, 0.0, 0.0)


def test_servo_scalar_helpers_are_numpys():
    from tacman_drake.servo import _clip, _norm, _push

    special = [0.0, -0.0, 1.0, -1.0, 0.5, 2.0, -2.0, math.nan, math.inf, -math.inf]
    for x in special + list(np.random.default_rng(5).normal(size=50)):
        for lo, hi in [(-0.0, 1.0), (0.0, 1.0), (-1.0, 0.0), (-1.0, -0.0), (-0.5, 0.5), (0.0, 0.0)]:
            assert _same(_clip(x, lo, hi), float(np.clip(x, lo, hi)))
    for v in [np.array([3.0, 4.0, 0.0]), np.array([-0.0, 0.0, 0.0]), np.array([1e-200, 1e-200, 0.0]),
              np.array([np.nan, 1.0, 0.0]), np.eye(4)[:3, 3], np.random.default_rng(6).normal(size=3)]:
        assert _same(_norm(v), float(np.linalg.norm(v)))
    ring = np.arange(12.0).reshape(4, 3)
    expected = np.roll(ring, -1, axis=0)
    expected[-1] = [-1.0, -2.0, -3.0]
    _push(ring, [-1.0, -2.0, -3.0])
    assert _same(ring, expected)


def _assert_same_state(a, b, codec):
    for name in codec.names:
        x, y = getattr(a, name), getattr(b, name)
        assert type(x) is type(y), name
        if isinstance(x, np.ndarray):
            assert _same(x, y), name
        elif isinstance(x, float):
            assert _same(x, y), name
        elif name == "poses" and x is not None:
            assert x.n == y.n and _same(x.t, y.t) and _same(x.X, y.X)
        elif name == "frames" and x is not None:
            for cx, cy in zip(x.clocks, y.clocks):
                for n in cx.__slots__:
                    u, w = getattr(cx, n), getattr(cy, n)
                    assert type(u) is type(w) and _same(u, w), n
            for mx, my in zip(x.p_SM, y.p_SM):
                assert (mx is None and my is None) or _same(mx, my)
            for Xx, Xy in zip(x.X_GS, y.X_GS):
                assert (Xx is None and Xy is None) or _same(Xx.GetAsMatrix4(), Xy.GetAsMatrix4())
        elif isinstance(x, (tuple, list)):
            assert len(x) == len(y), name
            for u, w in zip(x, y):
                assert type(u) is type(w), name
                assert _same(u, w) if isinstance(u, (np.ndarray, float)) else u == w, name
        else:
            assert x == y, name


def test_a_settled_state_is_what_unpack_reads_back():
    from tacman_drake.controller import state_codec
    from tacman_drake.params import TacManParams
    from tacman_drake.servo import TacManServo, _ServoState
    from tacman_drake.tactile import TactileFrames

    servo = TacManServo()
    codec = servo.state_codec
    s = _ServoState(frames=TactileFrames(), p_SM0=[GRID.copy(), GRID.copy()])
    s.frames.clocks[0].observe([0.01, 1.0], 0.02)
    s.frames.p_SM[0] = GRID.copy()
    s.fit = (0.1, 0.2, np.eye(3).T[:, ::-1], 0.0, np.zeros(3), np.ones(3), np.zeros(3), 0.5)  # a view
    s.art_n, s.travel, s.stage = 3, np.float64(0.25), True  # types the decode does not give
    s.constraints = np.zeros(6, dtype=np.float32)
    v = codec.pack(s)
    codec.settle(s, v)
    _assert_same_state(s, codec.unpack(v), codec)

    ccodec = state_codec(49, TacManParams())
    from tacman_drake.controller import _State

    c = _State(frames=TactileFrames(), cycle_positions=[np.full(3, float(k)) for k in range(9)])
    v = ccodec.pack(c)
    ccodec.settle(c, v)
    _assert_same_state(c, ccodec.unpack(v), ccodec)
    assert len(c.cycle_positions) == len(ccodec.unpack(v).cycle_positions)  # cut as Recent keeps it


def test_a_method_carries_its_state_only_over_an_unchanged_vector(servo_rig):
    """Along a servo run, every update's state object is what a fresh decode of the context's
    vector gives; a vector changed behind the method's back is decoded afresh."""
    from tactile_inputs import GRASP_DONE

    rig = servo_rig().calibrated()
    c, ctx = rig.c, rig.ctx
    seen = []
    original = c._load

    def load(context):
        s = original(context)
        fresh = c.state_codec.unpack(c._vector(context))
        fresh.fault = s.fault
        _assert_same_state(s, fresh, c.state_codec)
        seen.append(s)
        return s

    c._load = load
    rig.advance(GRASP_DONE + 0.1)
    assert len(seen) > 5 and any(a is b for a, b in zip(seen, seen[1:]))  # carried over
    vec = ctx.get_mutable_discrete_state(c._state_index).get_mutable_value()
    vec[c.state_codec.slice("travel").start] += 1.0  # changed behind its back
    n = len(seen)
    rig.advance(GRASP_DONE + 0.12)
    assert seen[n] is not seen[n - 1]
