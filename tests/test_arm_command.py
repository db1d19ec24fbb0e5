"""The arm's joint reference between differential-IK updates (``arm.command_interpolation``):
``hold`` emits the commander's state as it is, ``linear`` the first-order hold between updates
(against the analytic line through the state); bad values name the field; and
diagrams/arm_command_jitter.py: its jitter measure against a known signal, its bad input, and a
rerun of its committed drawer record, exactly (a deterministic simulation)."""

import json
import statistics
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from doc_pages import committed_records, missing_quotes, records_by_scenario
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
    np.testing.assert_allclose(out[:n], q_next - v * (t_k + dt - t), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out[n:], v)


@pytest.mark.parametrize("interpolation", ["hold", "linear"])
def test_across_an_update_linear_moves_on_where_hold_jumps(interpolation):
    """Half a millisecond either side of the update at 20 ms: ``linear`` moves by the two
    periods' velocities over 0.5 ms each (continuous), ``hold`` jumps by the new period's
    whole step."""
    before, state_before, dt = _commander_after(interpolation, 0.0195)
    after, state_after, _ = _commander_after(interpolation, 0.0205)
    n = len(state_before) // 2
    v_before, v_after = state_before[n:], state_after[n:]
    assert np.linalg.norm(v_after) > 1e-3
    step = after[:n] - before[:n]
    if interpolation == "linear":
        np.testing.assert_allclose(step, 0.0005 * (v_before + v_after), rtol=0, atol=1e-12)
    else:
        np.testing.assert_allclose(step, dt * v_after, rtol=0, atol=1e-12)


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
    def right(label, key):
        return c[label]["pads"]["right"][key]

    carried = [side(label, "shear_joint_end_vertical_um") for label in (rh, rl) for side in (left, right)]
    along = [side(label, "slip_end_vertical_mm") for label in (rh, rl) for side in (left, right)]
    k_s = load_scenario("revolute_1").gel.shear_stiffness
    expected = [
        f"(at {out['git_commit'][:7]}; `docs/results/arm_command_jitter.json`",
        f"servo's shear joint rings by {left(dh, 'shear_joint_jitter_um')} µm RMS at "
        f"{left(dh, 'shear_joint_jitter_hz')} Hz",
        f"and the penetration by {left(dh, 'normal_jitter_um')} µm; with `linear`, the first-order "
        f"hold of the same reference, by {left(dl, 'shear_joint_jitter_um')} µm and "
        f"{left(dl, 'normal_jitter_um')} µm",
        f"({c[dh]['time_to_success_s']} s and {c[dl]['time_to_success_s']} s, slip "
        f"{c[dh]['max_slip_mm']} and {c[dl]['max_slip_mm']} mm)",
        f"servo's shear joint rings by {left(rh, 'shear_joint_jitter_um')} µm and its penetration by "
        f"{left(rh, 'normal_jitter_um')} µm, {left(rl, 'shear_joint_jitter_um')} µm and "
        f"{left(rl, 'normal_jitter_um')} µm with `linear`, and its slip falls from {c[rh]['max_slip_mm']} "
        f"to {c[rl]['max_slip_mm']} mm; Tac-Man's from {c[th]['max_slip_mm']} to {c[tl]['max_slip_mm']} mm, "
        f"in {c[tl]['time_to_success_s']} s instead of {c[th]['time_to_success_s']} s (its start-and-stop "
        f"cycles read as {left(th, 'shear_joint_jitter_um')} and {left(tl, 'shear_joint_jitter_um')} µm",
        f"goes down the bar with it, by {c[rh]['command_sink_mm']} mm over `revolute_1`'s opening "
        f"({c[rl]['command_sink_mm']} mm with `linear`;",
        f"At the end the handle's slip along the bar is "
        f"{left(rh, 'slip_end_vertical_mm')} and {left(rl, 'slip_end_vertical_mm')} mm (across it "
        f"{left(rh, 'slip_end_across_mm')} and {left(rl, 'slip_end_across_mm')} mm; left pad)",
        f"shear joints along the bar end at {left(rh, 'shear_joint_end_vertical_um')} and "
        f"{right(rh, 'shear_joint_end_vertical_um')} µm ({left(rl, 'shear_joint_end_vertical_um')} and "
        f"{right(rl, 'shear_joint_end_vertical_um')} µm with `linear`), {min(carried) * 1e-6 * k_s:.2f}–"
        f"{max(carried) * 1e-6 * k_s:.2f} N at k_s = {k_s:g} N/m, while the handle slides "
        f"{min(along):.2f}–{max(along):.2f} mm along it",
    ]
    missing = missing_quotes("limits.md", expected)
    assert not missing, missing


def test_robustness_quotes_the_servo_with_the_interpolated_reference():
    """robustness.md's figures for the servo with ``linear`` come from its records at 0f8b5e3,
    against the held reference's (the paper suite at f12917c, the camera row at 9f42000)."""
    ideal = {"linear": records_by_scenario("eval_paper_servo_linear_0f8b5e3.jsonl"),
             "hold": records_by_scenario("eval_paper_servo_f12917c.jsonl")}
    camera = {"linear": records_by_scenario("eval_robust_servo_linear_0f8b5e3.jsonl", "gelsight_mini"),
              "hold": records_by_scenario("eval_robust_servo_9f42000.jsonl", "gelsight_mini")}
    names = sorted(camera["linear"])
    linear = [*camera["linear"].values(), *(ideal["linear"][k] for k in names)]
    assert len(names) == 24 and all(r["overlay"] == {"arm.command_interpolation": "linear"} for r in linear)
    stats = {}
    for kind in ("linear", "hold"):
        i, g = ideal[kind], camera[kind]
        ratios = {k: g[k]["time_to_success_s"] / i[k]["time_to_success_s"] for k in names}
        over = [k for k in names if ratios[k] > 1.5]
        slips = [g[k]["max_slip_mm"] for k in names]
        stats[kind] = dict(
            ideal_ok=sum(i[k]["success"] for k in names), camera_ok=sum(g[k]["success"] for k in names),
            within=24 - len(over), over=", ".join(f"{k} {ratios[k]:.2f}×" for k in over),
            slip_ok=sum(x <= 1.0 for x in slips), door=g["revolute_1"]["max_slip_mm"],
            pb_median=round(statistics.median(g[k]["max_slip_mm"] for k in names if k.startswith("pb")), 3))
    scale = [ideal["linear"][k]["time_to_success_s"] / ideal["hold"][k]["time_to_success_s"] for k in names]
    lin, hold = stats["linear"], stats["hold"]
    door = {kind: ideal[kind]["revolute_1"]["max_slip_mm"] for kind in ideal}
    expected = [
        f"The servo: {lin['ideal_ok']}/24 on the ideal sensor, at {min(scale):.2f}–{max(scale):.2f}× "
        f"its times with the held reference, `revolute_1` slipping {door['linear']} mm instead of "
        f"{door['hold']} mm",
        f"through `gelsight_mini` {lin['camera_ok']}/24, within 1.5× of its ideal time on {lin['within']} of "
        f"24 ({lin['over']}; held: {hold['within']} of 24, {hold['over'].replace(', ', ' and ')})",
        f"slip ≤ 1 mm on {lin['slip_ok']} of 24 (`revolute_1` {lin['door']} mm; held {hold['door']} mm)",
        f"the playboards' median slip through the camera rises to {lin['pb_median']} mm from "
        f"{hold['pb_median']} mm",
    ]
    missing = missing_quotes("robustness.md", expected)
    assert not missing, missing


def test_robustness_quotes_tacman_and_the_smoke_suite_with_the_interpolated_reference():
    """The smoke suite with ``linear`` against the held reference's committed records (which the
    same commit reproduces), and Tac-Man's gelsight_mini_averaged row with it against the held
    row (29a6686), as robustness.md quotes them."""
    smoke = committed_records("eval_smoke_linear_0f8b5e3.jsonl")
    held = {(r["method"], r["scenario"]): r for name, method in (("eval_smoke_b62a609.jsonl", "tacman"),
                                                                  ("eval_smoke_servo_b9117a9.jsonl", "servo"))
            for r in committed_records(name) if r["method"] == method}
    ratio = {m: [r["time_to_success_s"] / held[(m, r["scenario"])]["time_to_success_s"]
                 for r in smoke if r["method"] == m and r["success"]] for m in ("tacman", "servo")}
    assert len(ratio["tacman"]) == 6 and len(ratio["servo"]) == 6
    door = {r["method"]: r for r in smoke if r["scenario"] == "revolute_0"}["tacman"]
    row = records_by_scenario("eval_robust_tacman_linear_0f8b5e3.jsonl", "gelsight_mini_averaged")
    old = records_by_scenario("eval_robust_tacman_averaged.jsonl", "gelsight_mini_averaged")
    assert len(row) == 24
    assert all(r["overlay"]["arm.command_interpolation"] == "linear" for r in row.values())

    def pb5(records):
        return round(100 * statistics.mean(r["sr_w"] for r in records.values() if r["category"] == "PB-5"), 1)

    others = [row[k]["time_to_success_s"] / old[k]["time_to_success_s"] for k in row
              if row[k]["success"] and old[k]["success"]]
    expected = [
        f"Tac-Man opens {len(ratio['tacman'])}/6 at {min(ratio['tacman']):.2f}–{max(ratio['tacman']):.1f}× "
        f"its held times (`revolute_0` {door['time_to_success_s']} s against "
        f"{held[('tacman', 'revolute_0')]['time_to_success_s']} s), the servo {len(ratio['servo'])}/6 at "
        f"{min(ratio['servo']):.1f}–{max(ratio['servo']):.2f}×",
        f"Tac-Man is {sum(r['success'] for r in row.values())}/24 with PB-5 at {pb5(row)} % "
        f"({pb5(old)} % held)",
        f"`pb5_3` reaches {100 * row['pb5_3']['sr_w']:.1f} % at its 130 s cap "
        f"({100 * old['pb5_3']['sr_w']:.2f} %)",
        f"the others succeed at {min(others):.2f}–{max(others):.2f}× their held times",
    ]
    missing = missing_quotes("robustness.md", expected)
    assert not missing, missing


def test_the_committed_held_reference_smoke_rerun_equals_the_earlier_records():
    """A check of committed records (it runs nothing). With ``hold`` (the default) the commit that added
    ``linear`` reproduces the tactile methods' committed smoke records in every field but the run's
    own (commit, wall time, RTF, the scenario hash, which counts the new field)."""
    volatile = {"git_commit", "wall_time_s", "rtf", "scenario_hash", "key", "overlay"}
    rerun = committed_records("eval_smoke_hold_0f8b5e3.jsonl")
    held = {(r["method"], r["scenario"]): r for name, method in (("eval_smoke_b62a609.jsonl", "tacman"),
                                                                  ("eval_smoke_servo_b9117a9.jsonl", "servo"))
            for r in committed_records(name) if r["method"] == method}
    assert len(rerun) == 12 and {r["git_commit"][:7] for r in rerun} == {"0f8b5e3"}
    for r in rerun:
        old = held[(r["method"], r["scenario"])]
        assert {k: v for k, v in r.items() if k not in volatile} == \
            {k: v for k, v in old.items() if k not in volatile}, (r["method"], r["scenario"])
