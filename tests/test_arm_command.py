"""The arm's joint reference between differential-IK updates (``arm.command_interpolation``):
``hold`` emits the commander's state as it is, ``linear`` the first-order hold between updates
(against the analytic line through the state); bad values name the field; and
diagrams/arm_command_jitter.py: its jitter measure against a known signal, its bad input, and a
rerun of its committed drawer record, exactly (a deterministic simulation)."""

import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from doc_pages import page_text
from scripts import load_script
from tacman_drake.catalog import load_scenario
from tacman_drake.scenario import ScenarioError
from tacman_drake.station import MakeTacManStation, station_info

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = load_script(ROOT / "diagrams" / "arm_command_jitter.py", "arm_command_jitter_script")


def _commander_after(interpolation: str, t: float):
    """The station with its command 5 mm ahead of the start pose, advanced to t: the commander's
    desired_state output and its state [q_k+1, v] and period."""
    scenario = load_scenario("drawer", overlays={"arm.command_interpolation": interpolation})
    station = MakeTacManStation(scenario, sensors=False)
    info = station_info(station)
    context = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(context, info.X_WG0 @ RigidTransform([0.0, 0.0, 5e-3]))
    station.GetInputPort("grasp_force").FixValue(context, [0.0])
    simulator = Simulator(station, context)
    simulator.AdvanceTo(t)
    ik = station.GetSubsystemByName("diff_ik")
    ik_context = ik.GetMyContextFromRoot(context)
    state = np.array(ik_context.get_discrete_state(0).value())
    return np.array(ik.GetOutputPort("desired_state").Eval(ik_context)), state, scenario.arm.diff_ik_period


def test_hold_emits_the_integrated_positions_for_the_whole_period():
    out, state, _ = _commander_after("hold", 0.0135)
    np.testing.assert_array_equal(out, state)


@pytest.mark.parametrize("t", [0.0135, 0.0165, 0.0195])
def test_linear_is_the_line_from_the_period_start_to_the_integrated_positions(t):
    out, state, dt = _commander_after("linear", t)
    n = len(state) // 2
    q_next, v = state[:n], state[n:]
    assert np.linalg.norm(v) > 1e-3  # the arm is being moved
    t_k = np.floor(t / dt) * dt  # the last update (updates at k·period)
    np.testing.assert_allclose(out[:n], q_next - v * (t_k + dt - t), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out[n:], v)


def test_a_bad_interpolation_names_the_field():
    with pytest.raises((ScenarioError, ValueError), match="arm.command_interpolation must be hold or linear"):
        load_scenario("drawer", overlays={"arm.command_interpolation": "cubic"})


def test_jitter_of_a_ringing_signal_on_a_ramp_is_its_rms_and_frequency():
    t = np.arange(0.0, 1.0, 0.003)
    x = 0.05 * t + 1e-4 * np.sin(2 * np.pi * 33.3 * t)  # a ramp (removed) and 100 µm ringing
    rms, f = SCRIPT.jitter(t, x)
    # the 0.1 s moving mean (w = 33 samples) passes H = sin(π f w δt) / (w sin(π f δt)) of the sine
    w, f0, dt = 33, 33.3, 0.003
    H = np.sin(np.pi * f0 * w * dt) / (w * np.sin(np.pi * f0 * dt))
    assert rms == pytest.approx(abs(1 - H) * 1e-4 / np.sqrt(2), rel=0.01)
    assert f == pytest.approx(33.3, abs=1.0)
    with pytest.raises(ValueError, match="too few"):
        SCRIPT.jitter(t[:50], x[:50])


@pytest.mark.parametrize("text", ["drawer", "drawer:", ":servo", "drawer:fast", ""])
def test_bad_cases_are_refused_by_name(text, capsys):
    assert SCRIPT.main(["--cases", text, "--out", "/dev/null", "--figure", "/dev/null"]) == 2
    assert "NAME:METHOD" in capsys.readouterr().err


@pytest.mark.parametrize("interpolation", SCRIPT.INTERPOLATIONS)
def test_the_committed_drawer_record_reruns_exactly(interpolation):
    path = ROOT / "docs" / "results" / "arm_command_jitter.json"
    committed = json.loads(path.read_text(encoding="utf-8"))
    label = f"drawer servo, {interpolation}"
    scenario = load_scenario("drawer", overlays={"arm.command_interpolation": interpolation})
    res = SCRIPT.trace(scenario, "servo")
    assert SCRIPT.summary(res) == committed["cases"][label]


def test_limits_quotes_the_committed_study():
    """docs/limits.md's figures for the held and the interpolated reference are the committed
    record's (diagrams/arm_command_jitter.py), at the commit it names."""
    path = ROOT / "docs" / "results" / "arm_command_jitter.json"
    out = json.loads(path.read_text(encoding="utf-8"))
    c = out["cases"]

    def left(label, key):
        return c[label]["pads"]["left"][key]

    dh, dl = "drawer servo, hold", "drawer servo, linear"
    rh, rl = "revolute_1 servo, hold", "revolute_1 servo, linear"
    th, tl = "revolute_1 tacman, hold", "revolute_1 tacman, linear"
    expected = [
        f"(at {out['git_commit'][:7]}; `docs/results/arm_command_jitter.json`",
        f"servo's shear joint rings by {left(dh, 'shear_joint_jitter_um')} µm RMS at "
        f"{left(dh, 'shear_joint_jitter_hz')} Hz",
        f"and the penetration by {left(dh, 'normal_jitter_um')} µm; with `linear`, the first-order "
        f"hold of the same reference, by {left(dl, 'shear_joint_jitter_um')} µm and "
        f"{left(dl, 'normal_jitter_um')} µm",
        f"({c[dh]['time_to_success_s']} s and {c[dl]['time_to_success_s']} s, slip "
        f"{c[dh]['max_slip_mm']} and {c[dl]['max_slip_mm']} mm)",
        f"penetration rings by {left(rh, 'normal_jitter_um')} µm, {left(rl, 'normal_jitter_um')} µm with "
        f"`linear`, and its slip falls from {c[rh]['max_slip_mm']} to {c[rl]['max_slip_mm']} mm; Tac-Man's "
        f"from {c[th]['max_slip_mm']} to {c[tl]['max_slip_mm']} mm, in {c[tl]['time_to_success_s']} s "
        f"instead of {c[th]['time_to_success_s']} s",
        f"along the bar is {left(rh, 'slip_end_vertical_mm')} and {left(rl, 'slip_end_vertical_mm')} mm",
        f"the shear joint along the bar ends at {left(rh, 'shear_joint_end_vertical_um')} µm "
        f"({left(rl, 'shear_joint_end_vertical_um')} µm with `linear`)",
    ]
    text = page_text("limits.md")
    for fragment in expected:
        assert fragment in text, fragment
