"""Tests for tacman_drake.objects.playboard (the Bézier playboard).

Run: PYTHONPATH=. python -m pytest -q tests/test_playboard.py
"""

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import PlanarJoint
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from tacman_drake.objects.curves import BezierCurve, sample_control_points
from tacman_drake.objects.playboard import TRAIN_JOINT_NAME, PlayboardParams, make_playboard_sdf
from tacman_drake.objects.playboard_model import Playboard

# --------------------------------------------------------------------------------------------
# Pure geometry.


def test_straight_bezier_length_is_analytic():
    line = BezierCurve([[0.0, 0.0], [0.3, 0.4]])
    assert line.length == pytest.approx(0.5, abs=1e-14)
    assert line.arc_length(0.3) == pytest.approx(0.15, abs=1e-14)
    assert line.u_at_arc_length(0.4) == pytest.approx(0.8, abs=1e-12)
    # A cubic with collinear control points is the same segment, non-uniformly parametrised.
    cubic = BezierCurve([[0.0, 0.0], [0.05, 0.0], [0.35, 0.0], [0.4, 0.0]])
    assert cubic.length == pytest.approx(0.4, abs=1e-12)
    for s in (0.01, 0.13, 0.39):
        u = cubic.u_at_arc_length(s)
        assert cubic.point(u)[0] == pytest.approx(s, abs=1e-12)


def test_quadratic_length_matches_high_resolution_quadrature():
    from scipy.integrate import quad

    curve = BezierCurve([[0.0, 0.0], [0.25, 0.45], [0.4, -0.1]])

    def speed(u):
        return float(np.linalg.norm(curve.derivative(u)))

    for u in (1.0, 0.37):
        ref, err = quad(speed, 0.0, u, epsabs=1e-14, epsrel=1e-13, limit=500)
        assert err < 1e-12
        assert curve.arc_length(u) == pytest.approx(ref, abs=1e-12)
    assert curve.length == pytest.approx(quad(speed, 0, 1, epsabs=1e-14, limit=500)[0],
                                         abs=1e-12)
    # Round trip arc length -> u -> arc length.
    s = np.linspace(0.0, curve.length, 17)
    np.testing.assert_allclose(curve.arc_length(curve.u_at_arc_length(s)), s, atol=1e-12)


def test_projection_and_radius_of_curvature():
    # Parabolic arc y = h (1 − x²/a²): apex curvature 2h/a², i.e. R = a²/(2h).
    a, h = 0.2, 0.1
    curve = BezierCurve([[-a, 0.0], [0.0, 2 * h], [a, 0.0]])
    assert curve.min_radius_of_curvature() == pytest.approx(a * a / (2 * h), rel=1e-9)
    assert BezierCurve([[0, 0], [1, 1]]).min_radius_of_curvature() == math.inf
    # A point 1 cm off the curve along the normal projects back onto its foot point.
    for u in (0.1, 0.5, 0.83):
        n = np.array([-curve.tangent(u)[1], curve.tangent(u)[0]])
        p = curve.point(u) + 0.01 * n
        assert curve.closest_arc_length(p) == pytest.approx(curve.arc_length(u), abs=1e-9)
        assert curve.distance(p) == pytest.approx(0.01, abs=1e-9)


def _polyline_crosses_itself(pts: np.ndarray) -> bool:
    """Independent check: do two non-adjacent segments of the polyline intersect?"""
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    for i in range(len(pts) - 1):
        for j in range(i + 2, len(pts) - 1):
            a, b, c, d = pts[i], pts[i + 1], pts[j], pts[j + 1]
            if orient(a, b, c) != orient(a, b, d) and orient(c, d, a) != orient(c, d, b):
                return True
    return False


def test_self_intersection_flags_loops_and_close_legs_only():
    loop = BezierCurve(np.array([[0.0, 0.0], [0.3, 0.2], [-0.1, 0.2], [0.2, 0.0]]))
    assert _polyline_crosses_itself(loop.point(np.linspace(0, 1, 400)))  # it really loops
    assert loop.self_intersects(0.04)
    gentle = BezierCurve([[0.0, 0.0], [0.1, 0.08], [0.2, -0.08], [0.3, 0.0]])
    assert not _polyline_crosses_itself(gentle.point(np.linspace(0, 1, 400)))
    assert not gentle.self_intersects(0.04)
    # A hairpin whose two ends are 3 cm apart: no crossing, but closer than the 4 cm padding.
    hairpin = BezierCurve([[0.0, 0.0], [0.4, 0.0], [0.4, 0.03], [0.0, 0.03]])
    assert not _polyline_crosses_itself(hairpin.point(np.linspace(0, 1, 400)))
    assert hairpin.self_intersects(0.04)
    # Run-outs count: a curl whose end, extended 25 cm along its tangent, runs into the start.
    curl = BezierCurve([[0.0, 0.0], [0.3, 0.0], [0.3, 0.15], [0.2, 0.1]])
    assert not curl.self_intersects(0.01)
    assert not curl.self_intersects(0.01, extensions=(0.25, 0.0))
    assert curl.self_intersects(0.01, extensions=(0.0, 0.25))


@pytest.mark.parametrize("order", [2, 3, 4, 5])
def test_sampling_is_deterministic_fits_the_area_and_is_admissible(order):
    H, W, pad, r_min = 0.40, 0.60, 0.04, 0.035
    first = [sample_control_points(order, seed, H, W, pad, r_min) for seed in range(3)]
    again = [sample_control_points(order, seed, H, W, pad, r_min) for seed in range(3)]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(first[0], first[1]) and not np.allclose(first[1], first[2])
    for ctrl in first:
        assert ctrl.shape == (order + 1, 2)
        # Scaled to span exactly the H × W area (x along H, y along W) ...
        np.testing.assert_allclose(ctrl.min(axis=0), [-H / 2, -W / 2], atol=1e-12)
        np.testing.assert_allclose(ctrl.max(axis=0), [H / 2, W / 2], atol=1e-12)
        curve = BezierCurve(ctrl)
        pts = curve.point(np.linspace(0, 1, 2001))
        assert np.all(np.abs(pts[:, 0]) <= H / 2 + 1e-12)  # ... so the curve fits it
        assert np.all(np.abs(pts[:, 1]) <= W / 2 + 1e-12)
        assert curve.min_radius_of_curvature() >= r_min
        assert not curve.self_intersects(pad)


def test_sampling_gives_up_with_value_error():
    with pytest.raises(ValueError, match="no admissible"):
        sample_control_points(5, 0, min_radius=1.0, max_tries=5)
    with pytest.raises(ValueError, match="seed"):
        sample_control_points(3, -1)


# --------------------------------------------------------------------------------------------
# Parameters.


@pytest.mark.parametrize("kwargs, field", [
    ({"order": 1}, "order"),
    ({"order": 6}, "order"),
    ({"order": 2.0}, "order"),
    ({"seed": -1}, "seed"),
    ({"pin_radius": 0.0}, "pin_radius"),
    ({"area_W": float("nan")}, "area_W"),
    ({"eta": 0.7}, "eta"),
    ({"center_xyz": [0.3, 0.0]}, "center_xyz"),
    ({"control_points": [0.0, 0.0, 0.1, 0.1]}, "control_points"),
    ({"pin_spacing": 0.02}, "pin_spacing"),
    ({"min_radius_of_curvature": 0.02}, "min_radius_of_curvature"),
    ({"wall_thickness": 0.01}, "wall_thickness"),
    ({"translational_damping": -1.0}, "translational_damping"),
    ({"pin_wall_mu": -0.1}, "pin_wall_mu"),
])
def test_bad_params_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PlayboardParams(**kwargs)


def test_bad_handle_is_reported_with_prefix():
    p = PlayboardParams()
    p.handle.length = -0.1  # bypass HandleParams.__post_init__
    with pytest.raises(ValueError, match=r"pb\.handle\.length"):
        p.validate(prefix="pb.")


def test_params_load_with_yaml_load_typed():
    from pydrake.common.yaml import yaml_load_typed

    p = yaml_load_typed(schema=PlayboardParams, defaults=PlayboardParams(), data="""
order: 5
seed: 7
center_xyz: [0.4, 0.1, 0.06]
handle: {length: 0.10, standoff: 0.05}
""")
    assert (p.order, p.seed, p.center_xyz) == (5, 7, [0.4, 0.1, 0.06])
    assert (p.handle.length, p.handle.standoff, p.handle.depth) == (0.10, 0.05, 0.015)
    p.validate()


# --------------------------------------------------------------------------------------------
# SDF and kinematic model.


@pytest.fixture(scope="module")
def board():
    """An order-3 board with a tight bend (R_min ≈ 39 mm)."""
    return Playboard(PlayboardParams(order=3, seed=1))


def test_sdf_parses_with_one_planar_joint(board):
    plant = MultibodyPlant(0.003)
    (model,) = Parser(plant).AddModelsFromString(board.sdf, "sdf")
    plant.Finalize()
    assert plant.GetModelInstanceName(model) == "playboard"
    assert plant.num_positions() == 3 and plant.num_velocities() == 3
    joint = plant.GetJointByName(TRAIN_JOINT_NAME, model)
    assert isinstance(joint, PlanarJoint)
    p = board.params
    np.testing.assert_allclose(
        joint.default_damping_vector(),
        [p.translational_damping, p.translational_damping, p.rotational_damping])
    np.testing.assert_array_equal(plant.GetDefaultPositions(), [0.0, 0.0, 0.0])
    assert joint.parent_body().name() == "plane_anchor"
    assert joint.frame_on_parent().name() == "train_start"
    assert joint.child_body().name() == "train"
    for body in ("board", "train", "handle"):
        plant.GetBodyByName(body, model)
    assert plant.HasFrameNamed("handle_frame", model)
    assert plant.GetBodyByName("train").default_mass() == pytest.approx(p.train_mass)


def test_collision_setup(board):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.003, discrete_contact_approximation="sap",
                             contact_model="hydroelastic_with_fallback"), builder)
    Parser(plant).AddModelsFromString(board.sdf, "sdf")
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    by_body = {}
    for body in ("board", "train", "handle", "plane_anchor"):
        by_body[body] = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(body))
    assert by_body["plane_anchor"] == []
    names = sorted(inspector.GetName(g) for g in by_body["train"])
    assert names == ["playboard::pin_front", "playboard::pin_rear"]
    walls = by_body["board"]
    assert len(walls) > 20
    for pin in by_body["train"]:
        for wall in walls[:5] + walls[-2:]:
            assert not inspector.CollisionFiltered(pin, wall)  # the constraint
    (bar,) = by_body["handle"]
    assert all(inspector.CollisionFiltered(bar, w) for w in walls)
    for g in by_body["train"] + walls[:3]:
        props = inspector.GetProximityProperties(g)
        assert not props.HasProperty("hydroelastic", "compliance_type")  # point contact
        friction = props.GetProperty("material", "coulomb_friction")
        assert friction.static_friction() == pytest.approx(board.params.pin_wall_mu)
    # The bar: exactly the rigid-hydroelastic box of the other objects' handles.
    hp = board.params.handle
    props = inspector.GetProximityProperties(bar)
    assert props.GetProperty("hydroelastic", "resolution_hint") == pytest.approx(
        hp.mesh_resolution_hint)
    assert props.GetProperty("material", "coulomb_friction").static_friction() == \
        pytest.approx(hp.mu)
    assert props.GetProperty("material", "relaxation_time") == pytest.approx(hp.relaxation_time)
    np.testing.assert_allclose(inspector.GetShape(bar).size(), [hp.depth, hp.length, hp.height])


def test_start_pose_pins_on_centre_line(board):
    np.testing.assert_allclose(board.train_positions(0.0), 0.0, atol=1e-9)
    pins = board.pins_W(np.zeros(3))
    np.testing.assert_allclose(pins, board.pin_positions_W(0.0), atol=1e-9)
    assert np.max(board.path.distance(pins)) < 1e-6
    assert np.linalg.norm(pins[1] - pins[0]) == pytest.approx(board.params.pin_spacing)
    # The reference point projects onto B(eta).
    assert board.s_start == pytest.approx(board.curve.arc_length(board.params.eta))
    assert board.progress(np.zeros(3)) == pytest.approx(0.0, abs=1e-8)


def test_train_positions_progress_round_trip_and_target(board):
    for s in np.linspace(-0.005, board.max_progress, 23):
        q = board.train_positions(s)
        assert board.progress(q) == pytest.approx(s, abs=1e-7)
        pins = board.pins_W(q)
        assert np.max(board.path.distance(pins)) < 1e-6
        assert np.linalg.norm(pins[1] - pins[0]) == pytest.approx(board.params.pin_spacing)
    # At the target the front pin centre is at B(1); just before it has not reached it.
    front = board.pins_W(board.train_positions(board.target))[1]
    np.testing.assert_allclose(front, board.curve.point(1.0), atol=1e-6)
    assert board.success(board.train_positions(board.target))
    assert not board.success(board.train_positions(board.target - 1e-3))
    assert board.max_progress == pytest.approx(board.target + board.params.end_overtravel,
                                               abs=1e-4)


def test_X_WH_follows_the_curve(board):
    p = board.params
    z = p.center_xyz[2] + p.train_gap + p.train_height + p.handle.standoff
    sagitta = p.pin_spacing ** 2 / (8 * board.curve.min_radius_of_curvature())
    for s in np.linspace(0.0, board.target, 41):
        X = board.X_WH(s)
        R, o = X.rotation().matrix(), X.translation()
        assert o[2] == pytest.approx(z, abs=1e-12)
        # Origin above the curve: its projection is at s, within the pin chord's sagitta.
        assert board.path.project(o[:2]) == pytest.approx(board.s_start + s, abs=1e-6)
        assert board.path.distance(o[:2]) <= 1.05 * sagitta + 1e-6
        # H x down into the board, H y = the curve tangent (forward), H z = H x × H y.
        np.testing.assert_allclose(R[:, 0], [0, 0, -1], atol=1e-12)
        t = board.path.tangent(board.s_start + s)
        assert R[2, 1] == pytest.approx(0.0, abs=1e-12)
        assert R[:2, 1] @ t > math.cos(math.radians(3.0))
        np.testing.assert_allclose(np.cross(R[:, 0], R[:, 1]), R[:, 2], atol=1e-12)
    # On a straight groove the handle is exactly on the curve, along the tangent.
    straight = board.with_control_points(  # collinear control points (any order 2-5)
        np.array([[0.2, -0.2], [0.3, -1 / 15], [0.35, 0.0], [0.5, 0.2]]))
    X = straight.X_WH(0.1)
    assert straight.path.distance(X.translation()[:2]) < 1e-9
    np.testing.assert_allclose(X.rotation().matrix()[:2, 1], [0.6, 0.8], atol=1e-9)


def test_with_control_points_and_perturbed_prior(board):
    same = board.with_control_points(board.control_points)
    for s in (0.0, 0.2):
        assert same.X_WH(s).IsNearlyEqualTo(board.X_WH(s), 1e-9)
    noisy = board.perturbed(0.01, 3)
    np.testing.assert_array_equal(noisy.control_points[0], board.control_points[0])
    assert np.all(np.linalg.norm(noisy.control_points[1:] - board.control_points[1:],
                                 axis=1) > 0)
    np.testing.assert_array_equal(noisy.control_points,
                                  board.perturbed(0.01, 3).control_points)
    assert not noisy.X_WH(0.3).IsNearlyEqualTo(board.X_WH(0.3), 1e-4)
    with pytest.raises(ValueError, match="ctrl_W"):
        board.with_control_points(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="order"):
        board.with_control_points(np.zeros((7, 2)))


def test_make_playboard_sdf_is_deterministic():
    p = PlayboardParams(order=4, seed=2)
    assert make_playboard_sdf(p) == make_playboard_sdf(PlayboardParams(order=4, seed=2))
    assert make_playboard_sdf(p) != make_playboard_sdf(PlayboardParams(order=4, seed=3))
    assert "<collision name=\"wall_" not in make_playboard_sdf(p, include_groove=False)


# --------------------------------------------------------------------------------------------
# Physics: only pin–wall contact keeps the train on the curve.


class _Pusher(LeafSystem):
    """Pushes the train's reference point with a force of constant magnitude along the groove
    tangent (or its normal) at the train's current arc-length position."""

    def __init__(self, plant, board, force, direction):
        super().__init__()
        self._board, self._force, self._direction = board, force, direction
        self._body = plant.GetBodyByName("train").index()
        self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self.DeclareAbstractOutputPort(
            "forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc)

    def _calc(self, context, output):
        q = self.get_input_port().Eval(context)[:3]
        s = self._board.path.project(self._board.reference_point_W(q))
        t = self._board.path.tangent(s)
        d = t if self._direction == "tangent" else np.array([-t[1], t[0]])
        f = ExternallyAppliedSpatialForce()
        f.body_index = self._body
        f.p_BoBq_B = np.zeros(3)
        f.F_Bq_W = SpatialForce(np.zeros(3), self._force * np.array([d[0], d[1], 0.0]))
        output.set_value([f])


def _simulate(board, force, direction, duration, include_groove=True):
    """Returns times, planar-joint positions and the contact normals' largest |z| component."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(  # as scenario._default_plant_config
        time_step=0.003, discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback", contact_surface_representation="polygon"),
        builder)
    Parser(plant).AddModelsFromString(board.make_sdf(include_groove), "sdf")
    plant.Finalize()
    pusher = builder.AddSystem(_Pusher(plant, board, force, direction))
    builder.Connect(plant.get_state_output_port(), pusher.get_input_port())
    builder.Connect(pusher.get_output_port(), plant.get_applied_spatial_force_input_port())
    simulator = Simulator(builder.Build())
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    times, qs, nz = [], [], 0.0
    for t in np.arange(0.03, duration + 1e-9, 0.03):
        simulator.AdvanceTo(t)
        times.append(t)
        qs.append(plant.GetPositions(context).copy())
        results = plant.get_contact_results_output_port().Eval(context)
        assert results.num_hydroelastic_contacts() == 0
        for i in range(results.num_point_pair_contacts()):
            nz = max(nz, abs(results.point_pair_contact_info(i).point_pair().nhat_BA_W[2]))
    return np.array(times), np.array(qs), nz


def _groove_tolerance(board):
    """Pin centre distance to the centre line allowed by the groove: c/2 of play, + the wall
    chords' recess on the inside of bends (≤ 0.2 mm) + 0.3 mm of contact penetration."""
    return 0.5 * board.params.groove_clearance + 0.5e-3


def test_train_at_rest_stays_put(board):
    _, qs, _ = _simulate(board, 0.0, "tangent", 0.3)
    assert np.max(np.abs(qs)) < 1e-9  # the planar joint carries the weight


def test_tangential_push_drives_the_train_to_the_end_inside_the_groove(board):
    _, qs, nz = _simulate(board, 2.0, "tangent", 2.1)
    progress = np.array([board.progress(q) for q in qs])
    assert progress[10] > 0.05
    assert np.all(np.diff(progress) > -1e-3)  # moves forward (no jamming, no backing up)
    assert progress[-1] >= board.target  # it got to the far end ...
    assert progress[-1] <= board.max_progress + 1e-3  # ... and the end wall stopped it
    dist = np.array([board.path.distance(board.pins_W(q)) for q in qs])
    assert np.max(dist) <= _groove_tolerance(board)
    assert nz < 1e-3  # pin–wall contact normals are horizontal


def test_start_end_wall_stops_a_backward_push(board):
    _, qs, _ = _simulate(board, -2.0, "tangent", 0.5)
    progress = np.array([board.progress(q) for q in qs])
    assert progress[-1] == pytest.approx(-board.params.end_overtravel, abs=1e-3)


def test_perpendicular_push_barely_moves_the_train(board):
    _, qs, _ = _simulate(board, 2.0, "normal", 1.0)
    ref0 = board.reference_point_W(np.zeros(3))
    moved = np.array([np.linalg.norm(board.reference_point_W(q) - ref0) for q in qs])
    assert np.max(moved) <= board.params.groove_clearance
    assert abs(board.progress(qs[-1])) <= 1e-3
    dist = np.array([board.path.distance(board.pins_W(q)) for q in qs])
    assert np.max(dist) <= _groove_tolerance(board)


def test_without_the_groove_the_train_leaves_the_curve(board):
    """Control experiment: the same push, no walls: the constraint is the contact."""
    _, qs, _ = _simulate(board, 2.0, "normal", 0.6, include_groove=False)
    assert board.path.distance(board.reference_point_W(qs[-1])) > 0.05
