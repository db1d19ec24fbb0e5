"""TacManServo as a system: fixed inputs, periodic updates, each behaviour on its own.

No plant: the marker ports and the measured pose are fixed by hand, so each test states the
contact the servo sees and checks what it commands.

The rig is the ``servo_rig`` fixture (tests/conftest.py).
"""

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from tacman_drake.articulation import PORT_SIZE
from tacman_drake.controller import Stage, TacManParams, Termination
from tacman_drake.servo import SERVO_STATE_NAMES, ServoParams, TacManServo

from tactile_inputs import GRASP_DONE, REST, X_GS, X_WG0, pressed


def turned_about_x_G(p_S, side, angle):
    """The pad's reading when the pressed contact turns by ``angle`` about G's closing axis x."""
    X = X_GS[side]
    p_G = p_S @ X.rotation().matrix().T + X.translation()
    p_G = p_G @ RotationMatrix.MakeXRotation(angle).matrix().T
    return (p_G - X.translation()) @ X.rotation().matrix()


def test_grasp_holds_the_start_pose_and_outputs_have_their_sizes(servo_rig):
    rig = servo_rig()
    rig.set_markers(pressed(), pressed())
    rig.advance(0.3)
    assert rig.stage() == Stage.GRASP
    assert np.allclose(rig.command().GetAsMatrix4(), X_WG0.GetAsMatrix4())
    assert rig.out("grasp_force")[0] == pytest.approx(16.0)
    assert rig.out("articulation").shape == (PORT_SIZE,) and rig.out("articulation")[0] == 0  # unknown
    assert rig.out("servo_state").shape == (len(SERVO_STATE_NAMES),)
    assert rig.out("cycles")[0] == 0


def test_pull_starts_from_rest_along_r_within_the_acceleration_cap(servo_rig):
    p = ServoParams()
    rig = servo_rig(p).calibrated()
    X0 = rig.command()
    ticks = 10
    rig.advance(GRASP_DONE + ticks * p.period + 1e-6)
    d_G = X0.inverse().multiply(rig.command()).translation()  # the command's motion, in G
    r = np.array(TacManParams().direction_G)
    assert d_G @ r > 0
    assert np.linalg.norm(d_G - (d_G @ r) * r) < 1e-9  # no contact error: nothing but the pull
    # Starting from 0, the speed grows by at most a·dt per tick: travel ≤ a·dt²·(1 + … + n).
    assert d_G @ r <= p.max_acceleration * p.period ** 2 * ticks * (ticks + 1) / 2 + 1e-12
    assert rig.out("servo_state")[0] > 0  # commanded speed
    R = X0.rotation().inverse().multiply(rig.command().rotation())
    assert np.allclose(R.matrix(), np.eye(3))


@pytest.mark.parametrize("angle", [+0.01, -0.01])
def test_a_turned_contact_turns_the_command_after_it(angle, servo_rig):
    p = ServoParams(feedforward_rotation=False)
    rig = servo_rig(p).calibrated()
    rig.advance(GRASP_DONE + 2 * p.period + 1e-6)
    X_before = rig.command()
    rig.set_markers(turned_about_x_G(pressed(), "left", angle), turned_about_x_G(pressed(), "right", angle))
    rig.advance(GRASP_DONE + 3 * p.period + 1e-6)
    R = X_before.rotation().inverse().multiply(rig.command().rotation())
    rv = R.ToAngleAxis()
    w = rv.angle() * rv.axis()
    # E = T⁻¹ turns G by +angle about x: one tick of the feedback is K_R·angle·dt.
    assert w[0] == pytest.approx(p.rotation_gain * angle * p.period, rel=1e-6)
    assert abs(w[1]) < 1e-9 and abs(w[2]) < 1e-9
    assert rig.out("servo_state")[6] == pytest.approx(abs(angle), rel=1e-6)  # rotation error


def test_the_rotation_feedback_is_capped_by_the_loop_delay_the_stamps_show(servo_rig):
    # Frames 0.1 s old on arrival, one new frame a tick: the stamps show a loop delay
    # D = 0.1 + period/2 = 0.105 s, so K_R is capped at rotation_gain_delay/D = 4.76/s (< 10/s).
    p = ServoParams(feedforward_rotation=False)
    rig = servo_rig(p)
    age = 0.1

    def tick_to(t_end):
        n = int(round(rig.ctx.get_time() / p.period))
        while n * p.period <= t_end + 1e-9:
            for side in ("left", "right"):
                rig.c.GetInputPort(f"frame_stamp_{side}").FixValue(rig.ctx, [n * p.period - age, n])
            rig.advance(n * p.period + 1e-6)
            n += 1

    rig.set_markers(pressed(), pressed())
    tick_to(GRASP_DONE + 2 * p.period)
    assert rig.stage() == Stage.EXECUTE
    X_before = rig.command()
    angle = 0.01
    rig.set_markers(turned_about_x_G(pressed(), "left", angle), turned_about_x_G(pressed(), "right", angle))
    tick_to(GRASP_DONE + 3 * p.period)
    R = X_before.rotation().inverse().multiply(rig.command().rotation())
    w = R.ToAngleAxis().angle() * R.ToAngleAxis().axis()
    K = p.rotation_gain_delay / (age + 0.5 * p.period)
    assert K < p.rotation_gain
    assert w[0] == pytest.approx(K * angle * p.period, rel=1e-6)


def test_arm_that_does_not_follow_ends_in_reach_limit(servo_rig):
    p = ServoParams()
    rig = servo_rig(p).calibrated()  # X_WG_measured stays at X_WG0 while the command moves away
    rig.advance(GRASP_DONE + 2.0)
    assert rig.stage() == Stage.DONE
    assert rig.termination() == Termination.REACH_LIMIT
    lag = np.linalg.norm(X_WG0.inverse().multiply(rig.command()).translation())
    # It stopped running away once the lag passed the bound; the command stays finite and near.
    assert p.reach_error <= lag < 2 * p.reach_error
    assert np.all(np.isfinite(rig.command().GetAsMatrix4()))


def test_a_handle_that_never_moves_ends_in_handle_stopped(servo_rig):
    p = ServoParams(reach_error=1.0, reach_angle=3.0, start_timeout=0.5)
    rig = servo_rig(p).calibrated()
    rig.advance(GRASP_DONE + 0.45)
    assert rig.stage() == Stage.EXECUTE
    rig.advance(GRASP_DONE + 0.6)
    assert rig.termination() == Termination.HANDLE_STOPPED and rig.stage() == Stage.DONE


def test_all_markers_nan_faults_and_holds_a_finite_command(servo_rig):
    rig = servo_rig().calibrated()
    rig.advance(GRASP_DONE + 0.05)
    X_held = rig.command()
    bad = pressed()
    bad[:] = np.nan
    rig.set_markers(bad, pressed())
    rig.advance(GRASP_DONE + 0.2)
    assert rig.stage() == Stage.FAULT and rig.termination() == Termination.FAULT_MARKERS
    X = rig.command()
    assert np.all(np.isfinite(X.GetAsMatrix4()))
    assert np.allclose(X.GetAsMatrix4(), X_held.GetAsMatrix4(), atol=0.01 * 0.2)  # at most a tick on


def test_losing_the_contact_ends_the_episode(servo_rig):
    rig = servo_rig().calibrated()
    rig.set_markers(REST, REST)
    rig.advance(GRASP_DONE + 0.05)
    assert rig.stage() == Stage.DONE and rig.termination() == Termination.CONTACT_LOST


def test_no_contact_at_calibration_faults(servo_rig):
    rig = servo_rig()
    rig.advance(GRASP_DONE + 0.05)
    assert rig.stage() == Stage.FAULT and rig.termination() == Termination.FAULT_CALIBRATION


@pytest.mark.parametrize("field,value", [("max_speed", 0.0), ("rotation_gain", -1.0),
                                         ("schedule_start", 1.0), ("back_off", 2.0),
                                         ("velocity_window", 0.001), ("articulation_max_samples", 2)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        TacManServo(params=ServoParams(**{field: value}))


def _with_missing(p, fraction, seed):
    """The reading with ``fraction`` of its markers reported missing (NaN), as a tracker loses them."""
    q = p.copy()
    lost = np.random.default_rng(seed).choice(len(q), int(round(fraction * len(q))), replace=False)
    q[lost] = np.nan
    return q


def test_missing_markers_are_left_out_and_the_pull_carries_on(servo_rig):
    p = ServoParams()
    rig = servo_rig(p)
    rig.set_markers(_with_missing(REST, 0.2, 1), REST)  # C_0 itself has holes
    rig.sim.Initialize()
    rig.set_markers(_with_missing(pressed(), 0.2, 2), _with_missing(pressed(), 0.2, 3))
    rig.advance(GRASP_DONE + 1e-6)
    assert rig.stage() == Stage.EXECUTE  # calibrated on the markers it has
    X0 = rig.command()
    rig.advance(GRASP_DONE + p.period + 1e-6)
    assert 35 <= rig.out("constraints")[5] < 70  # of 70 pressed markers, those seen
    rig.set_markers(_with_missing(pressed(), 0.2, 4), _with_missing(pressed(), 0.2, 5))  # others lost now
    rig.advance(GRASP_DONE + 10 * p.period + 1e-6)
    assert rig.stage() == Stage.EXECUTE and rig.termination() == Termination.RUNNING
    X = rig.command()
    assert np.all(np.isfinite(X.GetAsMatrix4()))
    d_G = X0.inverse().multiply(X).translation()
    r = np.array(TacManParams().direction_G)
    assert d_G @ r > 0  # still pulling along r
    # The same contact with different markers missing is the same contact: no correction.
    assert np.linalg.norm(d_G - (d_G @ r) * r) < 1e-9
    dN, dS, fs, fd, eps, n = rig.out("constraints")
    assert dN == pytest.approx(1e-3) and dS == 0 and fd == 0 and n < 70
