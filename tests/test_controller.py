"""TacManController as a system: fixed inputs, periodic updates, stage by stage.

No plant here: the marker ports are fixed by hand, so each test states exactly which contact
the controller sees and checks what it commands.

The rig is the ``controller_rig`` fixture (tests/conftest.py).
"""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from tacman_drake.controller import Stage, TacManController, TacManParams, Termination

from tactile_inputs import GRASP_DONE, REST, X_GS, X_WG0, pressed


def _close(X, Y, tol=1e-9):
    return np.allclose(X.GetAsMatrix4(), Y.GetAsMatrix4(), atol=tol)


def test_grasp_holds_the_start_pose_and_ramps_the_force(controller_rig):
    rig = controller_rig()
    rig.set_markers(pressed(), pressed())
    rig.advance(0.1)
    assert rig.stage() == Stage.GRASP
    assert _close(rig.command(), X_WG0)
    assert rig.c.GetOutputPort("grasp_force").Eval(rig.ctx)[0] == pytest.approx(8.0)
    rig.advance(0.3)
    assert rig.c.GetOutputPort("grasp_force").Eval(rig.ctx)[0] == pytest.approx(16.0)


def test_calibration_records_epsilon_and_contact(controller_rig):
    rig = controller_rig().calibrated()
    dN, dS, fs, fd, eps, n = rig.constraints()
    assert eps == pytest.approx(0.5e-3)  # 0.5 × ΔN₍₈₎ on a flat 1 mm press
    assert n == 70  # 5 rows × 7 markers × 2 pads
    assert dN == pytest.approx(1e-3) and dS == 0 and fd == 0


def test_execution_advances_along_r_by_the_increment(controller_rig):
    p = TacManParams(speed_ramp_time=0.0)
    rig = controller_rig(p).calibrated()
    X0 = rig.command()
    ticks = 5
    rig.advance(GRASP_DONE + ticks * p.period + 1e-6)
    step = min(p.max_speed * p.period, p.delta0 * 0.5e-3)  # the paper's ε·δ0, under the speed cap
    expected = X0 @ RigidTransform(ticks * step * np.array(p.direction_G))
    assert _close(rig.command(), expected)
    assert rig.stage() == Stage.EXECUTE


def _trip(make_rig, params, left, right):
    rig = make_rig(params).calibrated()
    rig.advance(GRASP_DONE + 2 * rig.c.params.period + 1e-6)
    X_before = rig.command()
    rig.set_markers(left, right)
    rig.advance(GRASP_DONE + 3 * rig.c.params.period + 1e-6)
    return rig, X_before


def test_normal_deformation_bound_stops_execution(controller_rig):
    rig, X = _trip(controller_rig, TacManParams(), pressed(1.25e-3), pressed(1.0e-3))  # ≥ α·e_n = 1.2 mm
    assert rig.stage() == Stage.RECOVER
    assert _close(rig.command(), X)  # stopped: no increment on the tripping tick
    assert rig.constraints()[0] == pytest.approx(1.25e-3)


def test_shear_bound_stops_execution(controller_rig):
    # Shear-only trip: with δ0 large, only ΔS ≥ α·e_s can fire.
    params = TacManParams(e_s=1.0e-3, delta0=10.0, d=10e-3)
    left = pressed()
    left[np.abs(REST[:, 2]) <= 0.0061, 1] += 0.65e-3  # ΔS = 0.65 mm ≥ 0.6 mm
    rig, X = _trip(controller_rig, params, left, pressed())
    assert rig.stage() == Stage.RECOVER
    c = rig.constraints()
    assert c[1] == pytest.approx(0.65e-3) and c[2] < 0.6 * 10.0 and c[3] < 0.6 * 10e-3


def test_slip_ratio_bound_stops_execution(controller_rig):
    params = TacManParams(e_s=10e-3, d=10e-3)
    left = pressed(0.5e-3)
    left[np.abs(REST[:, 2]) <= 0.0061, 2] += 0.46e-3  # ΔS/ΔN = 0.92 ≥ α·δ0 = 0.9
    rig, X = _trip(controller_rig, params, left, pressed())
    assert rig.stage() == Stage.RECOVER
    assert rig.constraints()[2] == pytest.approx(0.92)


def test_deviation_bound_stops_execution(controller_rig):
    params = TacManParams(e_s=10e-3, delta0=10.0)
    shifted = [m.copy() for m in (pressed(), pressed())]
    for m in shifted:
        m[np.abs(REST[:, 2]) <= 0.0061, 2] += 0.25e-3  # f_d = 0.25 mm ≥ α·d = 0.24 mm
    rig, X = _trip(controller_rig, params, *shifted)
    assert rig.stage() == Stage.RECOVER
    assert rig.constraints()[3] == pytest.approx(0.25e-3)


def test_recovery_commands_the_kabsch_pose(controller_rig):
    # Fast glide limits so the whole Kabsch motion fits in one tick (the glide is tested below).
    params = TacManParams(speed_ramp_time=0.0, recovery_speed=1.0, recovery_angular_speed=10.0)
    rig = controller_rig(params).calibrated()
    # The handle turned 20 mrad about G's x axis and slid 0.3 mm along G y, relative to the
    # gripper: every contact marker in G moved by D.
    D = RigidTransform(RotationMatrix.MakeXRotation(0.02), [0, 0.3e-3, 0])
    markers = []
    for side in ("left", "right"):
        p_G = pressed() @ X_GS[side].rotation().matrix().T + X_GS[side].translation()
        p_G = p_G @ D.rotation().matrix().T + D.translation()
        X_SG = X_GS[side].inverse()
        markers.append(p_G @ X_SG.rotation().matrix().T + X_SG.translation())
    t_trip = GRASP_DONE + params.period + 1e-6
    rig.advance(t_trip - params.period)
    rig.set_markers(*markers)
    rig.advance(t_trip)
    X_trip = rig.command()
    assert rig.stage() == Stage.RECOVER
    # Hold while the contact settles, then Kabsch: T = D⁻¹, command X_trip·T⁻¹ = X_trip·D.
    settle_ticks = int(round(params.recover_settle_time / params.period))
    rig.advance(t_trip + (settle_ticks - 1) * params.period)
    assert _close(rig.command(), X_trip)
    rig.advance(t_trip + settle_ticks * params.period)
    assert _close(rig.command(), X_trip @ D, tol=1e-9)
    assert int(rig.c.GetOutputPort("cycles").Eval(rig.ctx)[0]) == 0
    # Contact restored: recovery ends, one cycle counted, execution resumes.
    rig.set_markers(pressed(), pressed())
    rig.advance(t_trip + (2 * settle_ticks + 2) * params.period)
    assert rig.stage() == Stage.EXECUTE
    assert int(rig.c.GetOutputPort("cycles").Eval(rig.ctx)[0]) == 1


def test_recovery_glides_within_its_speed_limits(controller_rig):
    params = TacManParams(speed_ramp_time=0.0)
    rig = controller_rig(params).calibrated()
    shifted = [m.copy() for m in (pressed(), pressed())]
    for m, sign in zip(shifted, (1, -1)):  # 1 mm along G y (S y is −G y on the right pad)
        m[np.abs(REST[:, 2]) <= 0.0061, 1] += sign * 1e-3
    rig.advance(GRASP_DONE + params.period + 1e-6)
    rig.set_markers(*shifted)
    t = GRASP_DONE + 2 * params.period + 1e-6
    rig.advance(t)
    X_trip = rig.command()
    settle_ticks = int(round(params.recover_settle_time / params.period))
    path = []
    for k in range(settle_ticks, settle_ticks + 8):
        rig.advance(t + k * params.period)
        path.append(rig.command().translation() - X_trip.translation())
    steps = np.linalg.norm(np.diff(np.array(path), axis=0), axis=1)
    assert np.all(steps <= params.recovery_speed * params.period + 1e-12)
    # 1 mm at 0.2 mm per tick: the goal X_trip·translation(+1 mm G y) is reached after 5 ticks.
    goal = X_trip @ RigidTransform([0, 1e-3, 0])
    np.testing.assert_allclose(path[-1], goal.translation() - X_trip.translation(), atol=1e-12)


@pytest.mark.parametrize("where", ["left", "right"])
@pytest.mark.parametrize("bad_value", [np.nan, np.inf])
def test_a_pad_with_every_marker_corrupt_faults_and_holds(where, bad_value, controller_rig):
    rig = controller_rig().calibrated()
    rig.advance(GRASP_DONE + 3 * 0.02 + 1e-6)
    X_hold = rig.command()
    bad = pressed()
    bad[:, 1] = bad_value  # every marker of the pad
    rig.set_markers(bad if where == "left" else pressed(), bad if where == "right" else pressed())
    rig.advance(GRASP_DONE + 10 * 0.02)
    assert rig.stage() == Stage.FAULT
    assert rig.termination() == Termination.FAULT_MARKERS
    assert _close(rig.command(), X_hold)
    assert np.all(np.isfinite(rig.command().GetAsMatrix4()))
    # A fault latches: good markers do not restart the controller.
    rig.set_markers(pressed(), pressed())
    rig.advance(GRASP_DONE + 20 * 0.02)
    assert rig.stage() == Stage.FAULT and _close(rig.command(), X_hold)


@pytest.mark.parametrize("bad_value", [np.nan, np.inf])
def test_single_missing_markers_are_left_out_and_the_method_carries_on(bad_value, controller_rig):
    """A tracker that loses a few markers: they leave the contact set, execution goes on, and
    the step is the same as with the full set (the constraints are far from their bounds)."""
    full, holey = controller_rig().calibrated(), controller_rig().calibrated()
    for rig in (full, holey):
        rig.advance(GRASP_DONE + 3 * 0.02 + 1e-6)
    bad = pressed()
    bad[[7, 24, 30], 1] = bad_value
    holey.set_markers(bad, pressed())
    for rig in (full, holey):
        rig.advance(GRASP_DONE + 10 * 0.02)
    assert holey.stage() == Stage.EXECUTE and holey.termination() == Termination.RUNNING
    assert np.all(np.isfinite(holey.command().GetAsMatrix4()))
    assert _close(holey.command(), full.command())
    assert not _close(holey.command(), X_WG0, tol=1e-5)  # it stepped along r


def test_missing_marker_input_faults_at_start():
    c = TacManController()
    ctx = c.CreateDefaultContext()
    c.GetInputPort("markers_left").FixValue(ctx, REST.ravel())
    for side in ("left", "right"):
        c.GetInputPort(f"X_GS_{side}").FixValue(ctx, X_GS[side])
    c.GetInputPort("X_WG_measured").FixValue(ctx, X_WG0)
    sim = Simulator(c, ctx)
    sim.Initialize()
    assert int(c.GetOutputPort("stage").Eval(ctx)[0]) == Stage.FAULT
    sim.AdvanceTo(0.1)
    assert int(c.GetOutputPort("termination").Eval(ctx)[0]) == Termination.FAULT_MARKERS


def test_wrong_size_markers_are_rejected_at_the_port():
    c = TacManController()
    ctx = c.CreateDefaultContext()
    with pytest.raises(RuntimeError):
        c.GetInputPort("markers_left").FixValue(ctx, np.zeros(3 * 48))


def test_too_few_correspondences_is_contact_lost(controller_rig):
    rig = controller_rig().calibrated()
    rig.advance(GRASP_DONE + 2 * 0.02 + 1e-6)
    X_hold = rig.command()
    lifted = REST.copy()
    lifted[[23, 24, 25], 0] = 1e-3  # 3 < min_correspondences = 4 markers left on the left pad
    rig.set_markers(lifted, pressed())
    rig.advance(GRASP_DONE + 3 * 0.02 + 1e-6)
    assert rig.stage() == Stage.DONE
    assert rig.termination() == Termination.CONTACT_LOST
    assert _close(rig.command(), X_hold)


def test_calibration_without_contact_faults(controller_rig):
    rig = controller_rig()
    rig.set_markers(REST, pressed())  # the left pad never touched
    rig.advance(GRASP_DONE + 1e-6)
    assert rig.stage() == Stage.FAULT
    assert rig.termination() == Termination.FAULT_CALIBRATION
    assert _close(rig.command(), X_WG0)


def test_travel_budget_ends_the_run(controller_rig):
    params = TacManParams(speed_ramp_time=0.0, travel_budget=0.002)
    rig = controller_rig(params).calibrated()
    rig.advance(GRASP_DONE + 10 * params.period)
    assert rig.stage() == Stage.DONE and rig.termination() == Termination.TRAVEL_BUDGET
    moved = np.linalg.norm(rig.command().translation() - X_WG0.translation())
    step = min(params.max_speed * params.period, params.delta0 * 0.5e-3)
    assert moved == pytest.approx(np.ceil(0.002 / step - 1e-9) * step)


def test_outputs_have_no_direct_feedthrough():
    c = TacManController()
    for i in range(c.num_output_ports()):
        for j in range(c.num_input_ports()):
            assert not c.HasDirectFeedthrough(j, i), (c.get_input_port(j).get_name(),
                                                      c.get_output_port(i).get_name())


@pytest.mark.parametrize("field, value", [("alpha", 1.5), ("d", -1.0), ("direction_G", [0, 0, 0]),
                                          ("direction_adaptation", 2.0)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"controller.{field}"):
        TacManController(TacManParams(**{field: value}))


def test_unconnected_pose_input_is_a_wiring_error():
    c = TacManController()
    ctx = c.CreateDefaultContext()
    c.GetInputPort("markers_left").FixValue(ctx, REST.ravel())
    c.GetInputPort("markers_right").FixValue(ctx, REST.ravel())
    with pytest.raises(RuntimeError, match="X_WG_measured is not connected"):
        Simulator(c, ctx).Initialize()


def test_increment_follows_delta0(controller_rig):
    # ε·δ0 with δ0 = 0.5 and ε = 0.5 mm: 0.25 mm per tick, below the 0.4 mm speed cap.
    params = TacManParams(speed_ramp_time=0.0, delta0=0.5)
    rig = controller_rig(params).calibrated()
    X0 = rig.command()
    rig.advance(GRASP_DONE + 4 * params.period + 1e-6)
    expected = X0 @ RigidTransform(4 * 0.25e-3 * np.array(params.direction_G))
    assert _close(rig.command(), expected)


def test_non_finite_pad_pose_faults_and_holds(controller_rig):
    rig = controller_rig().calibrated()
    rig.advance(GRASP_DONE + 2 * 0.02 + 1e-6)
    X_hold = rig.command()
    rig.c.GetInputPort("X_GS_left").FixValue(rig.ctx, RigidTransform([np.nan, 0, 0]))
    rig.advance(GRASP_DONE + 4 * 0.02)
    assert rig.stage() == Stage.FAULT and rig.termination() == Termination.FAULT_MARKERS
    assert _close(rig.command(), X_hold)


def test_fewer_than_three_correspondences_in_a_recovery_is_a_fit_fault_not_a_crash(controller_rig):
    """With min_correspondences lowered to 1, a contact shrunk to one marker per pad still counts
    as held; the recovery's Kabsch then has 2 points: the controller faults FAULT_FIT and holds."""
    rig = controller_rig(TacManParams(min_correspondences=1)).calibrated()
    rig.advance(GRASP_DONE + 2 * 0.02 + 1e-6)
    one = pressed()
    keep = 24  # the centre marker
    one[[k for k in range(len(one)) if k != keep], 0] = 0.0
    one[keep, 1] += 1e-3  # the contact moved 1 mm: f_d over the bound → recover
    rig.set_markers(one, one)
    rig.advance(GRASP_DONE + 12 * 0.02)
    assert rig.stage() == Stage.FAULT and rig.termination() == Termination.FAULT_FIT
    assert "at least 3" in rig.c.fault_message(rig.ctx)
    assert np.all(np.isfinite(rig.command().GetAsMatrix4()))


def test_an_out_of_bounds_grasp_is_squeezed_less_before_the_pull(controller_rig):
    # ΔN = 1.2 mm at the settling grasp: past grasp_dN_limit·α·e_n = 0.9·1.2 = 1.08 mm. After the
    # ramp (0.2 s) the squeeze is scaled by grasp_dN_target·α·e_n/ΔN = 0.9/1.2 = 0.75 (16 → 12 N);
    # still 1.2 mm grasp_regulation_wait = 0.1 s later, again (12 → 9 N); the calibration comes a
    # whole settle_time (0.4 s) after the last reduction.
    rig = controller_rig()
    rig.set_markers(pressed(1.2e-3), pressed(1.2e-3))
    rig.advance(0.19)
    assert rig.c.GetOutputPort("grasp_force").Eval(rig.ctx)[0] == pytest.approx(16.0 * 0.19 / 0.2)
    rig.advance(0.25)
    assert rig.c.GetOutputPort("grasp_force").Eval(rig.ctx)[0] == pytest.approx(12.0)
    rig.advance(0.31)
    assert rig.c.GetOutputPort("grasp_force").Eval(rig.ctx)[0] == pytest.approx(9.0)
    rig.set_markers(pressed(0.9e-3), pressed(0.9e-3))  # the gel answers the lighter squeeze
    rig.advance(0.69)
    assert rig.stage() == Stage.GRASP  # not yet 0.4 s after the reduction at 0.3 s
    rig.advance(0.7 + 1e-6)
    assert rig.stage() == Stage.EXECUTE
    assert rig.c.GetOutputPort("grasp_force").Eval(rig.ctx)[0] == pytest.approx(9.0)


def test_a_grasp_within_bounds_keeps_its_squeeze(controller_rig):
    rig = controller_rig().calibrated(1.0e-3)  # 1.0 mm < 1.08 mm
    assert rig.c.GetOutputPort("grasp_force").Eval(rig.ctx)[0] == pytest.approx(16.0)
