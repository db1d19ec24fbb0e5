"""The Fig. 8/9 objects, the pre-planned baseline's priors and the named object library.

Kinematics against hand-computed geometry, couplers and screws against their definitions in a
simulated plant, priors against the true model, the library's determinism and reach filter.
"""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (AddMultibodyPlant, ExternallyAppliedSpatialForce,
                                     MultibodyPlantConfig)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tacman_drake.objects import (HandleParams, ObjectKinematics, ObjectParams, hinge_line,
                                  joint_type, make_object_sdf, progress_unit, success_threshold)
from tacman_drake import library
from tacman_drake.priors import PAPER_XI_STD, make_prior
from tacman_drake.scenario import Scenario, ScenarioError
from tacman_drake.catalog import load_scenario
from tacman_drake.arm import initial_grasp_pose


def _radius(params) -> float:
    p_WO, a = hinge_line(params)
    r = ObjectKinematics(params).X_WH(0.0).translation() - np.asarray(p_WO)
    a = np.asarray(a)
    return float(np.linalg.norm(r - a * (a @ r)))


def test_microwave_handle_is_far_from_the_hinge():
    p = ObjectParams(kind="microwave", handle=HandleParams(orientation="vertical"))
    # hinge on the left edge (y = +w/2), bar 0.07 m in from the right edge, 0.04 m standoff
    assert _radius(p) == pytest.approx(math.hypot(p.front_width - 0.07, 0.04), abs=1e-9)
    assert joint_type("microwave") == "revolute"


def test_off_axis_door_hinge_is_inset():
    p = ObjectParams(kind="off_axis_door")
    assert p.resolved_hinge_inset == pytest.approx(0.10)
    assert _radius(p) == pytest.approx(math.hypot(p.front_width / 2 - 0.10, 0.04), abs=1e-9)
    # at 90° the handle has swung by the radius around the inset hinge
    kin = ObjectKinematics(p)
    p_WO, _ = hinge_line(p)
    p90 = kin.X_WH(math.pi / 2).translation()
    assert np.linalg.norm((p90 - p_WO)[:2]) == pytest.approx(_radius(p), abs=1e-9)


def test_vertical_handle_rolls_the_grasp():
    s = dataclasses.replace(Scenario(), object=ObjectParams(
        kind="microwave", handle=HandleParams(orientation="vertical")))
    X_WH = ObjectKinematics(s.object).X_WH(0.0)
    np.testing.assert_allclose(X_WH.rotation().col(1), [0, 0, 1], atol=1e-10)  # bar along z
    R_WG = initial_grasp_pose(s).rotation()
    np.testing.assert_allclose(R_WG.col(2), [1, 0, 0], atol=1e-10)  # still approaches along +x
    np.testing.assert_allclose(R_WG.col(0), [0, -1, 0], atol=1e-10)  # pinches across the bar


def _simulate(params, force_W, t=2.0):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=0.003, discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback"), builder)
    Parser(plant).AddModelsFromString(make_object_sdf(params), "sdf")
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyContextFromRoot(context)
    f = ExternallyAppliedSpatialForce()
    f.body_index = plant.GetBodyByName("handle").index()
    f.F_Bq_W = SpatialForce([0, 0, 0], force_W)
    plant.get_applied_spatial_force_input_port().FixValue(pc, [f])
    Simulator(diagram, context).AdvanceTo(t)
    return plant, pc


def test_ice_machine_slide_and_tilt_are_coupled():
    p = ObjectParams(kind="ice_machine")
    plant, pc = _simulate(p, [-3.0, 0, 0], t=1.0)
    slide = plant.GetJointByName("lid_slide").GetOnePosition(pc)
    tilt = plant.GetJointByName("lid_tilt").GetOnePosition(pc)
    assert slide > 0.02  # the pull opened it
    assert tilt == pytest.approx(p.slide_tilt_ratio * slide, rel=1e-3)
    kin = ObjectKinematics(p)
    assert kin.progress(plant.GetPositions(pc)) == pytest.approx(slide)
    X = plant.GetFrameByName("handle_frame").CalcPoseInWorld(pc)
    np.testing.assert_allclose(X.translation(), kin.X_WH(slide).translation(), atol=2e-4)
    # the handle pitches with the lid: its frame is the closed one turned about +y by the tilt
    c, sn = math.cos(tilt), math.sin(tilt)
    np.testing.assert_allclose(X.rotation().matrix(), [[c, 0, sn], [0, 1, 0], [-sn, 0, c]],
                               atol=1e-3)


def test_ice_machine_rests_closed():
    plant, pc = _simulate(ObjectParams(kind="ice_machine"), [0, 0, 0], t=1.0)
    assert abs(plant.GetJointByName("lid_slide").GetOnePosition(pc)) < 1e-3


def test_vise_advances_by_its_pitch():
    p = ObjectParams(kind="vise")
    plant, pc = _simulate(p, [0, 0.3, 0], t=1.5)  # push the bar sideways: the crank turns
    theta = plant.GetJointByName("vise_screw").GetOnePosition(pc)
    assert theta > 0.3
    kin = ObjectKinematics(p)
    dx = kin.X_WH(0.0).translation()[0] - kin.X_WH(theta).translation()[0]
    assert dx == pytest.approx(p.screw_pitch * theta / (2 * math.pi), rel=1e-9)
    X = plant.GetFrameByName("handle_frame").CalcPoseInWorld(pc)
    np.testing.assert_allclose(X.translation(), kin.X_WH(theta).translation(), atol=1e-9)
    assert progress_unit("vise") == "rad" and success_threshold("vise") == pytest.approx(math.pi / 2)


def test_vise_crank_is_balanced():
    plant, pc = _simulate(ObjectParams(kind="vise"), [0, 0, 0], t=1.0)
    assert abs(plant.GetJointByName("vise_screw").GetOnePosition(pc)) < 1e-6


def _rot(axis, angle):
    """Rodrigues: the rotation by ``angle`` about the unit ``axis``."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _X_WH_from_geometry(p, s):
    """(R_WH, p_WH) of the ice machine or the vise at progress s, by hand from the parameters as
    the module docstrings describe the mechanisms (no plant): the closed handle at the bar centre
    (x_front − standoff, y_center + dy, z_center + dz), parallel to world (rolled +90° about x
    if vertical), then
    * ice machine: slid by s along −x, and tilted by slide_tilt_ratio·s about +y through the
      lid's top edge on its back face, (x_front + front_thickness, ·, z_center + front_height/2);
    * vise: turned by s about −x through the front centre, advancing screw_pitch·s/2π along −x."""
    dy, dz = p.resolved_handle_offset
    p_H0 = np.array([p.x_front - p.handle.standoff, p.y_center + dy, p.z_center + dz])
    R_H0 = _rot([1, 0, 0], math.pi / 2 if p.handle.orientation == "vertical" else 0.0)
    if p.kind == "ice_machine":
        A = np.array([p.x_front + p.front_thickness, p.y_center, p.z_center + p.front_height / 2])
        R = _rot([0, 1, 0], p.slide_tilt_ratio * s)
        return R @ R_H0, A + R @ (p_H0 - A) + s * np.array([-1.0, 0, 0])
    assert p.kind == "vise"
    c, u = np.array([p.x_front, p.y_center, p.z_center]), np.array([-1.0, 0, 0])
    R = _rot(u, s)
    return R @ R_H0, c + R @ (p_H0 - c) + p.screw_pitch * s / (2 * math.pi) * u


@pytest.mark.parametrize("kind", ["drawer", "cabinet_left", "cabinet_bottom", "microwave",
                                  "off_axis_door", "ice_machine", "vise"])
def test_noise_free_prior_is_the_true_model(kind):
    p = ObjectParams(kind=kind)
    prior, kin = make_prior(p), ObjectKinematics(p)
    for s in np.linspace(0, kin.target, 5):
        X = prior.X_WH(s)
        if kind in ("ice_machine", "vise"):
            # their prior *is* ObjectKinematics.X_WH: check it against the hand-computed pose
            R_ref, p_ref = _X_WH_from_geometry(p, s)
            np.testing.assert_allclose(X.translation(), p_ref, atol=1e-9)
            np.testing.assert_allclose(X.rotation().matrix(), R_ref, atol=1e-9)
            continue
        X_err = X.inverse() @ kin.X_WH(s)
        assert np.linalg.norm(X_err.translation()) < 1e-9
        assert X_err.rotation().ToAngleAxis().angle() < 1e-9


@pytest.mark.parametrize("kind", ["ice_machine", "vise"])
def test_hand_computed_pose_moves_the_handle(kind):
    # the reference above is not a constant: at the target it is far from the closed pose
    p = ObjectParams(kind=kind)
    target = ObjectKinematics(p).target
    (R0, p0), (R1, p1) = _X_WH_from_geometry(p, 0.0), _X_WH_from_geometry(p, target)
    assert np.linalg.norm(p1 - p0) > 0.05
    angle = math.acos(np.clip((np.trace(R0.T @ R1) - 1) / 2, -1, 1))
    expected = p.slide_tilt_ratio * target if kind == "ice_machine" else target
    assert angle == pytest.approx(expected, rel=1e-9)


def test_revolute_prior_radius_error_is_xi():
    p = ObjectParams(kind="cabinet_left")
    xi = np.random.default_rng(3).normal(0.0, PAPER_XI_STD)
    prior = make_prior(p, xi_std=PAPER_XI_STD, rng=np.random.default_rng(3))
    assert prior.handle_speed == pytest.approx(_radius(p) + xi, abs=1e-12)
    assert make_prior(p, radius_scale=1.1).handle_speed == pytest.approx(1.1 * _radius(p))
    # the corrupted arc starts at the handle
    np.testing.assert_allclose(prior.X_WH(0).translation(),
                               ObjectKinematics(p).X_WH(0).translation(), atol=1e-12)


def test_prismatic_prior_direction_error_is_xi():
    p = ObjectParams(kind="drawer")
    xi = np.random.default_rng(5).normal(0.0, PAPER_XI_STD)
    prior = make_prior(p, xi_std=PAPER_XI_STD, rng=np.random.default_rng(5))
    d = prior.X_WH(0.1).translation() - prior.X_WH(0.0).translation()
    # the true direction is −x; a yaw by ξ about +z turns it to (−cos ξ, −sin ξ, 0)
    np.testing.assert_allclose(d / np.linalg.norm(d), [-math.cos(xi), -math.sin(xi), 0],
                               atol=1e-12)


def test_prior_rejects_bad_noise():
    with pytest.raises(ValueError, match="xi_std"):
        make_prior(ObjectParams(), xi_std=-1)
    with pytest.raises(ValueError, match="radius_scale"):
        make_prior(ObjectParams(kind="cabinet_left"), radius_scale=0)


def test_library_names_and_suites():
    assert library.category("prismatic_3") == "prismatic"
    assert library.category("revolute_24") == "revolute"
    assert library.category("pb4_11") == "PB-4"
    assert library.category("drawer") == "other"
    paper = library.suite_names("paper")
    assert len(paper) == 150 and len(set(paper)) == 150
    assert {library.category(n) for n in paper} == set(library.CATEGORIES)
    assert {library.category(n) for n in library.suite_names("smoke")} == set(library.CATEGORIES)
    with pytest.raises(ValueError, match="suite"):
        library.suite_names("huge")


def test_family_objects_are_deterministic_and_varied():
    a = load_scenario("prismatic_2")
    library._family_object.cache_clear()  # regenerate from scratch, not from the cache
    b = load_scenario("prismatic_2")
    assert a.object == b.object and a.object is not b.object and a.name == "prismatic_2"
    b.object.handle_offset[0] += 1.0  # a caller's edit must not leak into the library
    assert load_scenario("prismatic_2").object == a.object
    objects = [library.make_scenario(f"revolute_{k}").object for k in range(6)]
    assert len({(o.front_width, o.kind) for o in objects}) == 6
    assert {o.kind for o in objects} <= {"cabinet_left", "cabinet_right"}
    for o in objects:
        o.validate()
        assert o.handle.depth >= 0.014


def test_reach_filter_rejects_an_object_out_of_reach():
    near = dataclasses.replace(Scenario(), object=ObjectParams(kind="drawer"))
    far = dataclasses.replace(Scenario(), object=ObjectParams(kind="drawer", x_front=1.6))
    assert library._reachable(near)
    assert not library._reachable(far)


def test_unknown_library_index_is_an_error():
    with pytest.raises(ScenarioError, match="index too large"):
        load_scenario("prismatic_99999")
    with pytest.raises(ScenarioError, match="unknown scenario"):
        load_scenario("pb9_1")
    with pytest.raises(ScenarioError, match="unknown scenario"):  # one name per board: no "07"
        load_scenario("pb3_07")


def test_a_negative_radius_draw_is_an_arc_the_other_way():
    p = ObjectParams(kind="cabinet_left")
    r = _radius(p)
    prior = make_prior(p, radius_scale=1.0, rng=None, xi_std=0.0)
    from tacman_drake.priors import revolute_prior

    flipped = revolute_prior(p, radius_error=-2 * r, s_end=1.0)  # r_m = −r
    assert flipped.handle_speed == pytest.approx(r)
    # the flipped arc starts at the handle along the same tangent and bends the other way: it
    # is the true arc mirrored across the tangent line
    p0 = prior.X_WH(0.0).translation()
    np.testing.assert_allclose(flipped.X_WH(0.0).translation(), p0, atol=1e-12)
    t = prior.X_WH(1e-6).translation() - p0
    t /= np.linalg.norm(t)
    d_true = prior.X_WH(0.3).translation() - p0
    d_flip = flipped.X_WH(0.3).translation() - p0
    assert d_flip @ t == pytest.approx(d_true @ t, abs=1e-7)  # t by finite difference
    n_true, n_flip = d_true - (d_true @ t) * t, d_flip - (d_flip @ t) * t
    np.testing.assert_allclose(n_flip, -n_true, atol=1e-7)


def test_playboard_prior_moves_every_control_point_but_the_start():
    s = library.make_scenario("pb2_1")
    from tacman_drake.objects import Playboard

    board = Playboard(s.object.resolved_playboard)
    prior = make_prior(s.object, xi_std=PAPER_XI_STD, rng=np.random.default_rng(7))
    again = make_prior(s.object, xi_std=PAPER_XI_STD, rng=np.random.default_rng(7))
    noisy = board.perturbed(PAPER_XI_STD, np.random.default_rng(7))
    delta = noisy.control_points - board.control_points
    assert np.all(delta[0] == 0) and np.all(np.abs(delta[1:]) > 0)
    assert prior.s_end == pytest.approx(noisy.target) and prior.s_end == again.s_end
    np.testing.assert_allclose(prior.X_WH(0.1).GetAsMatrix4(), noisy.X_WH(0.1).GetAsMatrix4())
    assert make_prior(s.object).s_end == pytest.approx(board.target)  # σ = 0: the true groove


def test_the_boards_that_need_an_ik_restart_build():
    # pb3_2's start grasp is not found from PLAYBOARD_Q_NOMINAL alone; solve_arm_ik restarts.
    s = library.make_scenario("pb3_2")
    assert library._reachable(s)


def test_library_scenarios_carry_the_papers_noise_and_time_caps():
    for name in ("prismatic_0", "revolute_0", "pb4_0"):
        s = load_scenario(name)
        assert s.run.prior_xi_std == PAPER_XI_STD
        assert s.run.simulation_time >= 60


def test_bad_object_combinations_are_named():
    with pytest.raises(ValueError, match="hinge_inset"):
        ObjectParams(kind="drawer", hinge_inset=0.05)
    with pytest.raises(ValueError, match="handle_offset"):
        ObjectParams(kind="vise", handle_offset=[0.0, 0.1])


def test_smoke_playboards_are_reachable_along_the_whole_groove(capsys):
    """Playboards are not redrawn; the CLI's check runs the same IK along each groove (all 100
    of the paper suite pass: README, Object library)."""
    from tacman_drake.cli import main

    assert main(["scenarios", "--check-reach", "smoke"]) == 0
    assert capsys.readouterr().out.strip().endswith("6/6 reachable")


def test_a_playboard_out_of_reach_is_reported():
    s = library.make_scenario("pb2_0")
    s.arm.base_xyz = [-0.9, 0.0, 0.0]  # the arm moved back out of reach of the board
    assert not library.reachable(s)
