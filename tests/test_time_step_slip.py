"""diagrams/time_step_slip.py: its input checks, its extrapolation against an analytic line, the
committed study rerun for one case, and docs/limits.md's quotes rebuilt from the committed
records (the servo's door and drawer slip is the plant's position update; a playboard's is not)."""

import json
import re
from pathlib import Path

import pytest

from doc_pages import missing_quotes, page_text, records_by_scenario
from scripts import load_script
from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = load_script(ROOT / "diagrams" / "time_step_slip.py", "time_step_slip_script")
RESULTS = ROOT / "docs" / "results"


def _study(name):
    return json.loads((RESULTS / name).read_text(encoding="utf-8"))


@pytest.mark.parametrize("text", ["0.003,abc", "0.003,-0.001", "0.003", "0.003,0.003", "nan,0.001"])
def test_bad_time_steps_are_refused_by_name(text, capsys):
    assert SCRIPT.main(["--time_steps", text]) == 2
    err = capsys.readouterr().err
    assert "--time_steps" in err, err


def test_time_steps_are_taken_largest_first():
    assert SCRIPT.parse_time_steps("0.00075, 0.003,0.0015") == [0.003, 0.0015, 0.00075]


@pytest.mark.parametrize("steps", [(0.003, 0.0015, 0.00075), (0.004, 0.001), (0.002, 0.003)])
def test_richardson_recovers_the_intercept_of_an_error_linear_in_h(steps):
    s0, c = 0.3, 170.0  # mm, mm/s: s(h) = s0 + c·h
    assert SCRIPT.richardson(list(steps), [s0 + c * h for h in steps]) == pytest.approx(s0, abs=1e-12)


def test_the_committed_drawer_case_reruns_exactly():
    out = _study("time_step_slip.json")
    committed = out["cases"]["drawer servo"]["runs"][0]
    assert committed["time_step_s"] == 0.003
    r = SCRIPT.run_case("drawer", "servo", 0.003, out["overlays"])
    for key in committed:
        if key not in ("wall_time_s", "git_commit"):  # (the run's own)
            assert r[key] == committed[key], (key, r[key], committed[key])


def _runs(out, label):
    runs = out["cases"][label]["runs"]
    return [r["max_slip_mm"] for r in runs], runs[0], out["cases"][label]["slip_h0_mm"]


def test_limits_quotes_the_committed_study():
    held, linear = _study("time_step_slip.json"), _study("time_step_slip_linear.json")
    assert held["overlays"] == {} and linear["overlays"] == {"arm.command_interpolation": "linear"}
    assert held["git_commit"] == linear["git_commit"] and "+dirty" not in held["git_commit"]
    assert held["time_steps_s"] == linear["time_steps_s"] == [0.003, 0.0015, 0.00075]

    def three(slips):
        return f"{slips[0]}, {slips[1]} and {slips[2]} mm"

    rs, rs3, rs0 = _runs(linear, "revolute_1 servo")
    dr, _, dr0 = _runs(held, "drawer servo")
    pb, pb3, _ = _runs(held, "pb5_3 servo")
    tm, tm3, _ = _runs(linear, "revolute_1 tacman")
    hs, hs3, _ = _runs(held, "revolute_1 servo")

    def drift(out, label):
        return [r["predicted_drift_mm"] for r in out["cases"][label]["runs"]]

    rsd, drd, pbd = drift(linear, "revolute_1 servo"), drift(held, "drawer servo"), drift(held, "pb5_3 servo")
    tmd, hsd = drift(linear, "revolute_1 tacman"), drift(held, "revolute_1 servo")
    tm_rest = [a - b for a, b in zip(tm, tmd)]
    hs_rest = [a - b for a, b in zip(hs, hsd)]
    expected = [
        f"(at {held['git_commit'][:7]}; `docs/results/time_step_slip.json`",
        f"the servo on `revolute_1` slips {three(rs)} ({rs0} mm at h → 0",
        f"3 ms is {rs3['solved_slip_rate_mm_s']} mm/s (median); at the updated configuration it is "
        f"{rs3['updated_slip_rate_mm_s']} mm/s",
        f"a creep of ½·h·|Δa| in the pad's plane) is {rs3['bias_drift_rate_mm_s']} mm/s. Summed over the "
        f"pull as vectors in the pad's plane, it predicts {three(rsd)} of slip, 97 % of what the evaluator "
        f"measures. The arm's fastest joint is `{rs3['fastest_arm_joint']}`, at "
        f"{rs3['fastest_arm_joint_speed_rad_s']} rad/s median",
        f"drawer slip is mostly the same: {three(dr)} ({dr0} mm at h → 0), of which the drift predicts "
        f"{three(drd)}",
        f"`pb5_3` slips {three(pb)}, the drift predicts {three(pbd)} of it, and its two rates at 3 ms are "
        f"{pb3['solved_slip_rate_mm_s']} and {pb3['updated_slip_rate_mm_s']} mm/s",
        f"Tac-Man on `revolute_1` with `linear` slips {three(tm)}. Its median drift rate is small "
        f"({tm3['bias_drift_rate_mm_s']} mm/s",
        f"summed over its moves the drift predicts {three(tmd)}. What is left, {min(tm_rest):.2f}–"
        f"{max(tm_rest):.2f} mm at every step",
        f"the rates at 3 ms are {tm3['solved_slip_rate_mm_s']} mm/s against the servo's "
        f"{rs3['solved_slip_rate_mm_s']} mm/s",
        f"`revolute_1` slip is {three(hs)} at h = 3, 1.5 and 0.75 ms, not linear in h; "
        f"the drift predicted below accounts for {three(hsd)} of it (`docs/results/time_step_slip.json`), "
        f"and the contact's own slip rate is {hs3['solved_slip_rate_mm_s']} mm/s at 3 ms. What is left "
        f"grows at the finer steps ({hs_rest[0]:.2f}, {hs_rest[1]:.2f} and {hs_rest[2]:.2f} mm)",
    ]
    missing = missing_quotes("limits.md", expected)
    assert not missing, missing
    # What the page concludes from them. With linear the door's slip halves with h, goes to ~0 and is
    # the drift the bias accelerations predict (97 % at each step); the contact itself sticks. The
    # drawer's goes to ~0 too, the playboard's does not move with h. Tac-Man's remainder after the
    # drift is the same at every step (the contact's own); the held reference's is not.
    assert abs(rs0) < 0.01 and abs(dr0) < 0.01 and rs[0] / rs[1] == pytest.approx(2.0, abs=0.05)
    assert all(round(d / s, 2) == 0.97 for d, s in zip(rsd, rs))
    assert rs3["updated_slip_rate_mm_s"] > 100 * rs3["solved_slip_rate_mm_s"]
    assert abs(pb[0] - pb[2]) < 0.05 and max(pbd) < 0.2 * min(pb)
    assert max(tm_rest) - min(tm_rest) < 0.02 and hs_rest[2] > 2 * hs_rest[0]


def test_the_drift_follows_the_arms_posture_as_the_page_says():
    m = re.search(r'--set\s+"arm\.base_xyz=(\[[^]]+\])"\s+--set\s+arm\.command_interpolation=linear'
                  r"\s+--json\s+--stop_on_success`; the default is `\[-0\.2, 0\.15,\s+0\.0\]`\) "
                  r"`revolute_1` slips "
                  r"([0-9.]+) mm\s+\(([0-9.]+) mm from the default base\)", page_text("limits.md"))
    assert m, "docs/limits.md should quote revolute_1 with the arm's base moved"
    assert load_scenario("revolute_1").arm.base_xyz == [-0.2, 0.15, 0.0]
    default = _runs(_study("time_step_slip_linear.json"), "revolute_1 servo")[1]["max_slip_mm"]
    assert float(m.group(3)) == default
    near = run_episode(load_scenario("revolute_1", overlays=[f"arm.base_xyz={m.group(1)}",
                                                                "arm.command_interpolation=linear"]),
                       "servo", stop_on_success=True)
    assert near["success"] and near["max_slip_mm"] == pytest.approx(float(m.group(2)), abs=0.005)
    assert near["max_slip_mm"] < 0.7 * default


def test_tacman_with_the_held_reference_stalls_at_the_finer_steps_as_the_page_says():
    held = _study("time_step_slip.json")
    runs = held["cases"]["revolute_1 tacman"]["runs"]
    assert [r["success"] for r in runs] == [True, False, False]
    assert "Tac-Man stalls on `revolute_1` at 1.5 and 0.75 ms" in page_text("limits.md")


def test_tacman_with_the_held_reference_stalls_at_1_5_ms_where_the_page_says():
    m = re.search(r"`stalled` at ([0-9]+) % with ΔN at ([0-9.]+) mm, past α·e_n = ([0-9.]+) mm",
                  page_text("limits.md"))
    assert m, "docs/limits.md should say where Tac-Man stalls at 1.5 ms"
    scenario = load_scenario("revolute_1", overlays=[{"plant_config.time_step": 0.0015}])
    r = run_episode(scenario, "tacman", stop_on_success=True)
    assert r["termination"] == "stalled" and round(100 * r["progress"]) == int(m.group(1)), r["progress"]
    assert round(r["max_dN_mm"], 2) == float(m.group(2))
    assert scenario.controller.alpha * scenario.controller.e_n * 1e3 == pytest.approx(float(m.group(3)))


def test_robustness_quotes_the_servo_at_the_finer_step():
    """robustness.md's servo rows at a 1.5 ms plant step (with ``linear``), against the same
    rows at 3 ms (records at 0f8b5e3): what the slip and 1.5× targets read with the drift halved."""
    fine = {"ideal": records_by_scenario("eval_paper_servo_linear_h1.5ms_c1a7212.jsonl"),
            "camera": records_by_scenario("eval_robust_servo_linear_h1.5ms_c1a7212.jsonl", "gelsight_mini")}
    coarse = {"ideal": records_by_scenario("eval_paper_servo_linear_0f8b5e3.jsonl"),
              "camera": records_by_scenario("eval_robust_servo_linear_0f8b5e3.jsonl", "gelsight_mini")}
    names = sorted(fine["camera"])
    overlay = {"arm.command_interpolation": "linear", "plant_config.time_step": 0.0015}
    assert len(names) == 24 and sorted(fine["ideal"]) == names
    assert all(r["overlay"] == overlay and r["git_commit"].startswith("c1a7212")
               for kind in fine for r in fine[kind].values())

    def ratios(rows):
        return {k: rows["camera"][k]["time_to_success_s"] / rows["ideal"][k]["time_to_success_s"]
                for k in names}

    r_fine, r_coarse = ratios(fine), ratios(coarse)
    over = [k for k in names if r_fine[k] > 1.5]
    rigid = [k for k in names if not k.startswith("pb")]  # the drawers and the doors
    halved = [fine["ideal"][k]["max_slip_mm"] / coarse["ideal"][k]["max_slip_mm"] for k in rigid]
    slips = {k: fine["camera"][k]["max_slip_mm"] for k in names}
    worst = max(slips, key=slips.get)
    moved = max(abs(r_fine[k] - r_coarse[k]) for k in names if k.startswith("pb"))
    expected = [
        f"the servo {sum(r['success'] for r in fine['ideal'].values())}/24 on the ideal sensor and "
        f"{sum(r['success'] for r in fine['camera'].values())}/24 through `gelsight_mini`",
        f"drawer's and door's slip on the ideal sensor is {min(halved):.3f}–{max(halved):.3f} of its "
        f"3 ms figure (`revolute_1` {coarse['ideal']['revolute_1']['max_slip_mm']} → "
        f"{fine['ideal']['revolute_1']['max_slip_mm']} mm",
        f"slip ≤ 1 mm on {sum(x <= 1.0 for x in slips.values())} of 24 (at most {slips[worst]} mm, "
        f"`{worst}`; `revolute_1` {slips['revolute_1']} mm, 3 ms "
        f"{coarse['camera']['revolute_1']['max_slip_mm']} mm)",
        f"within 1.5× of its ideal time on {24 - len(over)} of 24 ("
        + ", ".join(f"`{k}` {r_fine[k]:.2f}×" for k in over) + ")",
        f"the playboards' camera cost moves by up to {moved:.2f}× between the two steps",
    ]
    missing = missing_quotes("robustness.md", expected)
    assert not missing, missing


def test_replot_draws_the_figure_from_a_committed_study_and_runs_nothing(tmp_path):
    out = tmp_path / "replot.png"
    assert SCRIPT.main(["--replot", str(RESULTS / "time_step_slip.json"), "--figure", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
