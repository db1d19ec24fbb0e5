"""The numbers the pages quote in prose are the committed records' numbers.

A table under docs/results/ is checked by regenerating it (tests/test_committed_tables.py); a
sentence that quotes a count, a median or a worst case from the same records is checked here:
each claim is recomputed from the committed JSONL and its text must stand on the page as it is
written there. A record changed without its sentence, or a sentence edited without its records,
fails.
"""

import json
import math
import statistics
import sys
from pathlib import Path

import pytest

from tacman_drake.batch.suite import ROBUST_ROWS
from doc_pages import committed_records as _records, page_text, records_by_scenario

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
CATEGORIES = ("prismatic", "revolute", "PB-2", "PB-3", "PB-4", "PB-5")
SERVO_PAPER = "eval_paper_servo_f12917c.jsonl"  # the servo's paper suite, as results.md and README quote it
# Its whole robust suite, as robustness.md quotes it: f12917c's 23 rows, and the rows eaf0fa8 (the
# delay cap on K_R) and 9f42000 (the first pull's ramp) reran in the later files, whose records
# replace the earlier ones (as in the table).
SERVO_ROBUST = ("eval_robust_servo_f12917c.jsonl", "eval_robust_servo_eaf0fa8.jsonl",
                "eval_robust_servo_9f42000.jsonl", "eval_robust_servo_averaged.jsonl")
# Tac-Man's: the rows before the static average, and the three rows with it (becb6c0, 29a6686).
TACMAN_ROBUST = ("eval_robust_tacman.jsonl", "eval_robust_sensor_tacman.jsonl",
                 "eval_robust_tacman_averaged.jsonl")
TACMAN_PAPER = "eval_paper_tacman_10a4cfb.jsonl"
AVERAGED_ROWS = ("noise_2zeta_averaged", "noise_1zeta_averaged", "gelsight_mini_averaged")


def _latest(names):
    """The records of ``names`` merged by episode key, a later file's record winning (as
    analysis/plot_suite.py merges them)."""
    merged = {}
    for name in names:
        merged.update((r["key"], r) for r in _records(name))
    return list(merged.values())


def _in(category, records):
    return [r for r in records if r["category"] == category]


def _median_time(records):
    return statistics.median(r["time_to_success_s"] for r in records if r["success"])


def _by_row(records):
    rows = {}
    for r in records:
        rows.setdefault(r["row"], []).append(r)
    return rows


def _by_scenario(records):
    return {r["scenario"]: r for r in records}


def _time_ratios(records, ideal):
    """Each success's time to success over its object's time in ``ideal`` (records by scenario)."""
    return [r["time_to_success_s"] / ideal[r["scenario"]]["time_to_success_s"]
            for r in records if r["success"]]


def _srw(records, category):
    """SR_W of ``category`` (%): the mean over its objects' records."""
    return 100 * statistics.mean(r["sr_w"] for r in _in(category, records))


def _ended(r):
    """How a failed episode is quoted: `scenario` `termination` at SR_W %."""
    return f"`{r['scenario']}` `{r['termination']}` at {100 * r['sr_w']:.0f} %"


def _worst_slip(records):
    r = max(records, key=lambda r: r["max_slip_mm"])
    return r["scenario"], r["max_slip_mm"]


def _paper_suite_claims():
    """The sentences of docs/results.md's "Every method on the full suite", from its records."""
    tac = _records("eval_paper_tacman_10a4cfb.jsonl")
    servo = _records(SERVO_PAPER)
    base = _records("eval_paper_baselines_b36a41c.jsonl")
    pre = [r for r in base if r["method"] == "preplanned"]
    imp = [r for r in base if r["method"] == "impedance"]
    assert len(pre) == len(imp) == len(servo) == 150

    def opened(records, category):
        return sum(r["success"] for r in _in(category, records))

    def srw(records, category):
        return f"{_srw(records, category):.1f}"

    playboards = [c for c in CATEGORIES if c.startswith("PB")]
    pb_opened = {name: sum(opened(recs, c) for c in playboards)
                 for name, recs in (("pre", pre), ("imp", imp))}
    tac_medians = [_median_time(_in(c, tac)) for c in CATEGORIES]
    servo_medians = [_median_time(_in(c, servo)) for c in CATEGORIES]
    ratios = [a / b for a, b in zip(tac_medians, servo_medians)]
    door, door_slip = _worst_slip(_in("revolute", tac))
    servo_door, servo_door_slip = _worst_slip(_in("revolute", servo))
    _, pb_slip = _worst_slip([r for c in playboards for r in _in(c, tac)])
    door_cycles = statistics.median(r["cycles"] for r in _in("revolute", tac))
    return [
        f"pre-planned {opened(pre, 'prismatic')}/25, impedance {opened(imp, 'prismatic')}/25",
        f"pre-planned opens {opened(pre, 'revolute')} of 25 doors and {pb_opened['pre']} of 100 playboards, "
        f"impedance {opened(imp, 'revolute') + pb_opened['imp']}",
        f"pre-planned {srw(pre, 'PB-2')} → {srw(pre, 'PB-5')} %, impedance {srw(imp, 'PB-2')} → "
        f"{srw(imp, 'PB-5')} % from PB-2 to PB-5",
        f"Tac-Man opens {sum(r['success'] for r in tac)} of its {len(tac)} episodes",
        f"at {min(ratios):.1f}–{max(ratios):.1f}× the servo's time",
        "medians " + " / ".join(f"{m:.2f}" for m in tac_medians) + " s",
        "against the servo's " + " / ".join(f"{m:.2f}" for m in servo_medians) + " s",
        f"Its doors take {door_cycles:g} execute–recover cycles (median)",
        f"`{door}`, slips {door_slip:.2f} mm (the servo's worst, `{servo_door}`, {servo_door_slip:.2f} mm)",
        f"the playboards slip ≤ {pb_slip:.2f} mm",
    ]


def _camera_claims():
    """docs/robustness.md's ``gelsight_mini`` bullet, from the robust suite's committed records and
    the servo's paper suite on the ideal sensor."""
    servo = [r for r in _latest(SERVO_ROBUST) if r["row"] == "gelsight_mini"]
    tac = [r for r in _records("eval_robust_sensor_tacman.jsonl") if r["row"] == "gelsight_mini"]
    ideal = _by_scenario(_records(SERVO_PAPER))
    assert len(servo) == len(tac) == 24

    failed = [r for r in servo if not r["success"]]
    tac_worst = min(CATEGORIES, key=lambda c: _srw(tac, c))
    playboards = [r for r in servo if r["category"].startswith("PB")]

    def ratio_range(records):
        lo, hi = (f"{x:.1f}" for x in (min(_time_ratios(records, ideal)), max(_time_ratios(records, ideal))))
        return f"{lo}×" if lo == hi else f"{lo}–{hi}×"

    def slip_range(slips):
        return f"{min(slips):.1f}–{max(slips):.1f} mm"

    successes = [r for r in servo if r["success"]]
    failures = ("" if not failed else " (" + " and ".join(r["scenario"] for r in failed)
                + f" end `{failed[0]['termination']}` at "
                + " and ".join(f"{100 * r['sr_w']:.0f} %" for r in failed) + ")")
    return [
        f"The servo: {len(successes)}/24, "
        f"SR_W ≥ {min(_srw(servo, c) for c in CATEGORIES):.1f} % in every category{failures}",
        f"Tac-Man: {sum(r['success'] for r in tac)}/24, {tac_worst} at {_srw(tac, tac_worst):.1f} %",
        f"{ratio_range(_in('revolute', servo))} on the doors and "
        f"{ratio_range(playboards)} on the playboards, "
        f"where the slip grows to {slip_range([r['max_slip_mm'] for r in playboards if r['success']])} "
        f"({slip_range([ideal[r['scenario']]['max_slip_mm'] for r in playboards])[:-3]} mm ideal)",
        f"the 1.5× target is met on {sum(x <= 1.5 for x in _time_ratios(servo, ideal))} of the 24 "
        f"(at most {max(_time_ratios(servo, ideal)):.2f}×), the slip ≤ 1 mm target on "
        f"{sum(r['max_slip_mm'] <= 1.0 for r in successes)} of the {len(successes)} successes"
        + "".join(f" ({', '.join(over)})" for over in [[
            f"`{r['scenario']}` {r['max_slip_mm']:.2f} mm, {ideal[r['scenario']]['max_slip_mm']:.2f} mm ideal"
            for r in successes if r["max_slip_mm"] > 1.0]] if over),
    ]


def _tacman_row_claims():
    """docs/robustness.md on Tac-Man's complete robust rows, from its committed records."""
    records = [r for name in TACMAN_ROBUST for r in _records(name)]
    rows = _by_row(records)
    assert all(len(v) <= 24 for v in rows.values()), {k: len(v) for k, v in rows.items()}
    rows = {k: v for k, v in rows.items() if len(v) == 24}  # the complete rows (a partial one is resumable)

    def opened(row):
        return f"{sum(r['success'] for r in rows[row])}/24"

    def failed(row):
        (r,) = [r for r in rows[row] if not r["success"]]
        return r["scenario"], f"{100 * r['sr_w']:.0f} %"

    digit, late = failed("digit"), failed("latency_50ms")
    ((kalman,), (slippery,)) = ([r for r in rows[row] if not r["success"]]
                                for row in ("noise_1zeta_filtered", "mu_x0.5"))
    assert digit[0] == late[0]
    smooth = failed("noise_1zeta_smoothed")
    raw = [r for r in rows["noise_1zeta"] if not r["success"]]
    assert all(r["termination"] == "timeout" for r in raw)
    raw_at = [100 * r["sr_w"] for r in raw]
    still = [r for r in rows["noise_2zeta"] if r["category"] in ("prismatic", "revolute")]
    pb = [100 * r["sr_w"] for r in rows["noise_2zeta"] if r["category"].startswith("PB")]
    return [
        f"complete ({len(rows)} of {len(ROBUST_ROWS)}, {sum(map(len, rows.values()))} episodes)",
        f"through `digit` and 50 ms of latency it opens {opened('digit')} "
        f"({digit[0]} reaches its time cap at {digit[1]} and {late[1]}), "
        f"through 20 ms {opened('latency_20ms')}, with the shear mean at ζ "
        f"{opened('noise_1zeta_smoothed')} ({smooth[0]} at {smooth[1]}), with 10 % of its markers lost "
        f"{opened('dropout_10pct')}, and raw at ζ {opened('noise_1zeta')} ("
        + ", ".join(r["scenario"] for r in raw)
        + f" reach their time caps at {min(raw_at):.0f}–{max(raw_at):.0f} %)",
        f"with 20 % of its markers lost {opened('dropout_20pct')}, "
        f"with r turned 20° {opened('direction_20deg')}, with a 5 N push {opened('push_5N')}, "
        f"with μ ×1.5 {opened('mu_x1.5')}, with the mass ×3 {opened('mass_x3')}, "
        f"with the damping ×3 {opened('damping_x3')}, with r turned 30° {opened('direction_30deg')}",
        f"with the Kalman filter at ζ {opened('noise_1zeta_filtered')} ({kalman['scenario']} reaches its "
        f"{kalman['sim_time_s']:.0f} s cap at {100 * kalman['sr_w']:.0f} %), with μ ×0.5 "
        f"{opened('mu_x0.5')} ({slippery['scenario']} `{slippery['termination']}` at "
        f"{100 * slippery['sr_w']:.0f} %, {slippery['cycles']} cycles) and with a 15 N push "
        f"{opened('push_15N')}",
        f"Tac-Man {opened('noise_2zeta')} (the drawers and doors stall at the start, SR_W ≤ "
        f"{max(100 * r['sr_w'] for r in still):.0f} %; the playboards stall or reach their time caps at "
        f"{min(pb):.0f}–{max(pb):.0f} %)",
    ]


@pytest.mark.parametrize("claim", _tacman_row_claims())
def test_the_tacman_robust_rows_prose_quotes_its_committed_records(claim):
    assert claim in page_text("robustness.md"), f"docs/robustness.md should say: {claim!r}"


@pytest.mark.parametrize("claim", _camera_claims())
def test_the_camera_sensor_prose_quotes_its_committed_records(claim):
    assert claim in page_text("robustness.md"), f"docs/robustness.md should say: {claim!r}"


def _readme_claims():
    """The README's methods table: each method's paper-suite count, the servo's time against Tac-Man's."""
    tac = _by_scenario(_records("eval_paper_tacman_10a4cfb.jsonl"))
    servo = _by_scenario(_records(SERVO_PAPER))
    base = _records("eval_paper_baselines_b36a41c.jsonl")
    assert tac.keys() == servo.keys() and len(tac) == 150
    ratios = [servo[k]["time_to_success_s"] / tac[k]["time_to_success_s"] for k in tac]

    def counts(method):
        recs = [r for r in base if r["method"] == method]
        pb = [r for r in recs if r["category"].startswith("PB")]
        return (f"paper suite: {sum(r['success'] for r in _in('prismatic', recs))}/25 drawers, "
                f"{sum(r['success'] for r in _in('revolute', recs))}/25 doors, "
                f"{sum(r['success'] for r in pb)}/{len(pb)} playboards")

    return [
        f"{sum(r['success'] for r in tac.values())}/150 on the paper suite |",
        f"{sum(r['success'] for r in servo.values())}/150 on the paper suite at "
        f"{min(ratios):.2f}–{max(ratios):.2f}× Tac-Man's time per object "
        f"(median {statistics.median(ratios):.2f}×)",
        counts("preplanned"),
        counts("impedance"),
    ]


@pytest.mark.parametrize("claim", _readme_claims())
def test_the_readme_methods_table_quotes_the_committed_records(claim):
    assert claim in " ".join((ROOT / "README.md").read_text(encoding="utf-8").split()), \
        f"README.md should say: {claim!r}"


@pytest.mark.parametrize("claim", _paper_suite_claims())
def test_the_paper_suite_prose_quotes_its_committed_records(claim):
    assert claim in page_text("results.md"), f"docs/results.md should say: {claim!r}"


def test_a_quoted_claim_follows_its_records(monkeypatch):
    """The check is live: with one Tac-Man door's time changed, the quoted door median changes."""
    original = _records

    def edited(name):
        records = original(name)
        if name == "eval_paper_tacman_10a4cfb.jsonl":
            doors = sorted((r for r in records if r["category"] == "revolute"),
                           key=lambda r: r["time_to_success_s"])
            for r in doors[len(doors) // 2:]:
                r["time_to_success_s"] += 100.0
        return records

    monkeypatch.setattr(sys.modules[__name__], "_records", edited)
    text = page_text("results.md")
    assert not all(claim in text for claim in _paper_suite_claims())


def _feedforward_rows():
    """docs/servo.md's before/after table of the feed-forward change, from the committed records."""
    before_ideal = _by_scenario(_records("eval_paper_servo_fb8cbdc.jsonl"))
    after_ideal = _by_scenario(_records("eval_paper_servo_b9117a9.jsonl"))
    def camera(name):
        return _by_scenario(r for r in _records(name) if r["row"] == "gelsight_mini")

    before_cam, after_cam = camera("eval_robust_servo.jsonl"), camera("eval_robust_servo_b9117a9.jsonl")
    assert len(before_cam) == len(after_cam) == 24

    def median(records, keys):
        return _median_time([records[k] for k in keys])

    rows = []
    for category in CATEGORIES:
        keys = [k for k, r in after_cam.items() if r["category"] == category]
        assert len(keys) == 4 and set(keys) <= set(before_cam)

        def cam(records):
            return f"{median(records, keys):.2f} s ({sum(records[k]['success'] for k in keys)}/4)"

        def slip(records):
            return max(records[k]["max_slip_mm"] for k in keys)

        rows.append(f"| {category} | {median(before_ideal, keys):.2f} s | {median(after_ideal, keys):.2f} s "
                    f"| {cam(before_cam)} | {cam(after_cam)} "
                    f"| ≤ {slip(before_cam):.2f} → ≤ {slip(after_cam):.2f} mm |")
    return rows


@pytest.mark.parametrize("row", _feedforward_rows())
def test_the_servo_feedforward_table_quotes_its_committed_records(row):
    assert row in (ROOT / "docs" / "servo.md").read_text(encoding="utf-8").splitlines(), \
        f"docs/servo.md should have the row: {row!r}"


def _servo_suite_claims():
    """docs/robustness.md on the servo's whole robust suite (f12917c's records, eaf0fa8's and
    9f42000's in place of those they reran), from its committed records."""
    rows = _by_row(_latest(SERVO_ROBUST))
    order = [name for name, _ in ROBUST_ROWS]
    assert sorted(rows) == sorted(order) and all(len(v) == 24 for v in rows.values()), \
        {k: len(v) for k, v in rows.items()}
    ideal = _by_scenario(_records(SERVO_PAPER))

    def ratios(row):
        values = _time_ratios(rows[row], ideal)
        return f"{min(values):.2f}–{max(values):.2f}×", f"{statistics.median(values):.2f}×"

    def opened(row):
        return f"{sum(r['success'] for r in rows[row])}/24"

    def failures(row):
        return ", ".join(_ended(r) for r in rows[row] if not r["success"])

    whole = [row for row in order if all(r["success"] for r in rows[row])]
    rest = [row for row in order if row not in whole]
    (p0,) = [r for r in rows["noise_2zeta_smoothed"] if r["scenario"] == "prismatic_0"]
    raw2, smooth1 = ratios("noise_2zeta"), ratios("noise_1zeta_smoothed")
    smooth2 = ratios("noise_2zeta_smoothed")
    return [
        f"complete at f12917c, eaf0fa8, 9f42000 and 29a6686 ({sum(map(len, rows.values()))} episodes, "
        f"{sum(r['success'] for v in rows.values() for r in v)} successes)",
        f"it opens 24/24 on {len(whole)} of the {len(order)} rows ("
        + ", ".join(f"`{row}`" for row in whole) + ")",
        "; ".join(f"`{row}` {opened(row)} ({failures(row)})" for row in rest),
        f"raw 2ζ {opened('noise_2zeta')} at {raw2[0]} its ideal time (median {raw2[1]})",
        f"smoothed 2ζ {opened('noise_2zeta_smoothed')} at {smooth2[0]}, median {smooth2[1]}, "
        f"`prismatic_0` {p0['time_to_success_s']:.2f} s against "
        f"{ideal['prismatic_0']['time_to_success_s']:.1f} s, and at ζ "
        f"{opened('noise_1zeta_smoothed')} at {smooth1[0]}",
    ]


@pytest.mark.parametrize("claim", _servo_suite_claims())
def test_the_servo_robust_suite_prose_quotes_its_committed_records(claim):
    assert claim in page_text("robustness.md"), f"docs/robustness.md should say: {claim!r}"


def _averaged_claims():
    """docs/robustness.md on the ``_averaged`` rows (the static average), from their committed
    records against each method's paper-suite records on the ideal sensor."""
    tac = _by_row(_records("eval_robust_tacman_averaged.jsonl"))
    servo = _by_row(_records("eval_robust_servo_averaged.jsonl"))
    assert sorted(tac) == sorted(servo) == sorted(AVERAGED_ROWS)
    assert all(len(v) == 24 for v in (*tac.values(), *servo.values()))
    ideal = {"tacman": _by_scenario(_records(TACMAN_PAPER)), "servo": _by_scenario(_records(SERVO_PAPER))}
    names = {"noise_2zeta_averaged": "2ζ", "noise_1zeta_averaged": "ζ",
             "gelsight_mini_averaged": "`gelsight_mini`"}

    def row_claim(records):
        method = records[0]["method"]
        ratios = _time_ratios(records, ideal[method])
        srw = min(_srw(records, c) for c in CATEGORIES)
        failed = [r for r in records if not r["success"]]
        return (f"{sum(r['success'] for r in records)}/24 (SR_W ≥ {srw:.1f} % in every category"
                + "".join(f"; {_ended(r)}" for r in failed)
                + f"), at {min(ratios):.2f}–{max(ratios):.2f}× its ideal time, median "
                f"{statistics.median(ratios):.2f}×")

    gel_ratios = _time_ratios(servo["gelsight_mini_averaged"], ideal["servo"])
    plain = _time_ratios([r for r in _latest(SERVO_ROBUST) if r["row"] == "gelsight_mini"], ideal["servo"])
    return [
        "Tac-Man through the static average: "
        + "; ".join(f"{names[row]} {row_claim(tac[row])}" for row in AVERAGED_ROWS),
        "The servo through it: "
        + "; ".join(f"{names[row]} {row_claim(servo[row])}" for row in AVERAGED_ROWS),
        f"the 1.5× target met on {sum(x <= 1.5 for x in gel_ratios)} of the 24 through `gelsight_mini` "
        f"({sum(x <= 1.5 for x in plain)} without it)",
    ]


@pytest.mark.parametrize("claim", _averaged_claims())
def test_the_averaged_rows_prose_quotes_its_committed_records(claim):
    assert claim in page_text("robustness.md"), f"docs/robustness.md should say: {claim!r}"


def _recovery_claims():
    """docs/robustness.md on Tac-Man's recoveries under noise, from the committed output of
    diagrams/recovery_under_noise.py."""
    out = json.loads((RESULTS / "recovery_under_noise.json").read_text(encoding="utf-8"))
    cases = out["cases"]
    assert list(cases) == ["ideal", "2ζ, shear mean", "2ζ, shear mean + static average"]
    ideal, smooth, avg = cases.values()

    def fd(c):
        return f"{c['fd_check_min']:.3f}–{c['fd_check_max']:.3f}"

    return [
        f"ideal, {ideal['cycles']} cycles, progress {ideal['progress']}, {ideal['one_iteration']} of "
        f"{ideal['recoveries']} recoveries of one iteration, f_d at the checks after a recovery motion "
        f"{fd(ideal)} of α·d (median {ideal['fd_check_median']:.3f})",
        f"with the shear mean alone, {smooth['cycles']} cycles, progress {smooth['progress']}, "
        f"{smooth['at_max_iterations']} of {smooth['recoveries']} recoveries at "
        f"`max_recovery_iterations`, f_d {fd(smooth)} (median {smooth['fd_check_median']:.3f}) "
        f"against the resume level {smooth['resume_level']}",
        f"with the static average, {avg['cycles']} cycles, progress {avg['progress']}, "
        f"{avg['one_iteration']} of {avg['recoveries']} of one iteration, f_d {fd(avg)} "
        f"(median {avg['fd_check_median']:.3f})",
    ]


@pytest.mark.parametrize("claim", _recovery_claims())
def test_the_recovery_prose_quotes_its_committed_output(claim):
    assert claim in page_text("robustness.md"), f"docs/robustness.md should say: {claim!r}"


def _layer_loop_claims():
    """docs/gel.md on the layer marker field in the loop (ε floor scaled), from its smoke records
    against the rigid field's paper-suite records of the same objects."""
    layer = _records("eval_smoke_layer.jsonl")
    rigid = {"servo": _by_scenario(_records(SERVO_PAPER)),
             "tacman": _by_scenario(_records("eval_paper_tacman_10a4cfb.jsonl"))}
    servo = [r for r in layer if r["method"] == "servo"]
    tac = [r for r in layer if r["method"] == "tacman"]
    assert len(servo) == len(tac) == 6

    def ratio(r):
        return r["time_to_success_s"] / rigid[r["method"]][r["scenario"]]["time_to_success_s"]

    (p0,) = [r for r in servo if r["scenario"] == "prismatic_0"]
    others = [ratio(r) for r in servo if r is not p0]
    (t0,) = [r for r in tac if r["scenario"] == "prismatic_0"]
    pb = [ratio(r) for r in tac if r["success"] and r["category"].startswith("PB")]
    failed = [r for r in tac if not r["success"]]
    opened = ("none", "one", "two", "three", "four", "five", "all six")
    return [
        f"the servo opens {opened[sum(r['success'] for r in servo)]} (`prismatic_0` "
        f"{p0['time_to_success_s']} s against {rigid['servo']['prismatic_0']['time_to_success_s']} s with "
        f"the rigid field, the others {min(others):.1f}–{max(others):.2f}× their rigid-field time)",
        f"Tac-Man {opened[sum(r['success'] for r in tac)]} ("
        + ", ".join(_ended(r) for r in failed)
        + f"; the drawer {rigid['tacman']['prismatic_0']['time_to_success_s']} s → "
        f"{t0['time_to_success_s']} s, the playboards {min(pb):.2f}–{max(pb):.2f}× their rigid-field time)",
    ]


@pytest.mark.parametrize("claim", _layer_loop_claims())
def test_the_layer_field_loop_prose_quotes_its_committed_records(claim):
    assert claim in page_text("gel.md"), f"docs/gel.md should say: {claim!r}"


BASELINE_ROBUST = "eval_robust_baselines.jsonl"
MARKER_FIELDS = ("max_dN_mm", "max_dS_mm", "initial_contact")
"""The record fields the evaluator reads from the marker fields (what sensor noise changes)."""
RUN_FIELDS = ("wall_time_s", "rtf", "git_commit", "scenario_hash", "suite", "key", "package_version",
              "drake_version", "row", "perturb", "perturbation")
"""The fields that name the run rather than the episode's outcome."""


def _baseline_rows():
    rows = {}
    for r in _records(BASELINE_ROBUST):
        rows.setdefault((r["row"], r["method"]), []).append(r)
    return rows


def _baseline_row_claims():
    """docs/robustness.md on the baselines' robust rows, from their committed records and the
    paper suite's records of the same objects."""
    rows = _baseline_rows()
    from tacman_drake.batch.suite import ROBUST_BASELINE_ROWS

    assert sorted({row for row, _ in rows}) == sorted(ROBUST_BASELINE_ROWS)
    assert all(len(v) == 24 for v in rows.values()) and len(rows) == 2 * len(ROBUST_BASELINE_ROWS)
    objects = {r["scenario"] for v in rows.values() for r in v}
    paper = [r for r in _records("eval_paper_baselines_b36a41c.jsonl") if r["scenario"] in objects]

    def opened(row, method):
        recs = [r for r in paper if r["method"] == method] if row is None else rows[(row, method)]
        return f"{sum(r['success'] for r in recs)}/24"

    def three(row_names, method):
        a = [opened(row, method) for row in row_names]
        return ", ".join(a[:-1]) + " and " + a[-1]

    turned = ("direction_10deg", "direction_20deg", "direction_30deg")
    pushed = ("push_5N", "push_15N")
    return [
        f"The baselines' {len(ROBUST_BASELINE_ROWS)} rows are complete "
        f"({sum(map(len, rows.values()))} episodes",
        f"Unperturbed, on these 24 objects, the pre-planned pull opens {opened(None, 'preplanned')} and "
        f"the impedance pull {opened(None, 'impedance')}",
        f"With r turned 10°, 20° and 30° the pre-planned pull opens {three(turned, 'preplanned')}, the "
        f"impedance pull {three(turned, 'impedance')}; with a 5 N and a 15 N push the pre-planned pull "
        f"{three(pushed, 'preplanned')}, the impedance pull {three(pushed, 'impedance')}",
    ]


@pytest.mark.parametrize("claim", _baseline_row_claims())
def test_the_baseline_robust_rows_prose_quotes_its_committed_records(claim):
    assert claim in page_text("robustness.md"), f"docs/robustness.md should say: {claim!r}"


def test_the_baselines_noise_rows_are_the_paper_suites_records_but_for_the_markers():
    """robustness.md: the baselines read no markers, so a noise row is their paper-suite record of
    the same object in every outcome field; only the marker statistics differ."""
    paper = {(r["method"], r["scenario"]): r for r in _records("eval_paper_baselines_b36a41c.jsonl")}
    rows = _baseline_rows()
    for row in ("noise_1zeta", "noise_2zeta"):
        for method in ("preplanned", "impedance"):
            for r in rows[(row, method)]:
                a = paper[(method, r["scenario"])]
                differ = {k for k in set(a) | set(r) if a.get(k) != r.get(k)} - set(RUN_FIELDS)
                assert differ <= set(MARKER_FIELDS), (row, method, r["scenario"], differ)
    assert "The noise rows are a control" in page_text("robustness.md")


def _cell_records(name):
    """docs/results/NAME's sweep records by (scenario, method, the cell's settings as sorted items)."""
    return {(r["scenario"], r["method"], tuple(sorted(r["cell"].items()))): r for r in _records(name)}


def _sweep_row_claims():
    """results.md's missing-markers row and limits.md's cabinet_bottom sweep, from their records
    (once measured in prose only)."""
    d = _cell_records("dropout_sweep.jsonl")
    door = [d[("cabinet_left", "servo", (("sensor.dropout", v),))] for v in (0.0, 0.1, 0.2)]
    drawer = d[("drawer", "servo", (("sensor.dropout", 0.2),))]
    pert = tuple(sorted({"perturb.direction_deg": 20.0, "perturb.noise_mm": 0.05,
                         "perturb.dropout": 0.2}.items()))
    tac, servo = d[("cabinet_left", "tacman", pert)], d[("cabinet_left", "servo", pert)]
    assert all(r["success"] for r in door + [drawer, tac, servo])
    c = _cell_records("cabinet_bottom_tacman.jsonl")
    light, heavy = (c[("cabinet_bottom", "tacman", (("object.moving_mass", m),))] for m in (0.05, 0.5))
    tilt = [c[("cabinet_bottom", "tacman", (("controller.tilt_from_normal", v),))] for v in (True, False)]
    assert light["success"] and not heavy["success"] and not any(r["success"] for r in tilt)
    return [
        ("results.md", "servo: 60° at " + " / ".join(f"{r['time_to_success_s']:g}" for r in door)
         + " s, slip " + " / ".join(f"{r['max_slip_mm']:.2f}" for r in door) + " mm"),
        ("results.md", f"--stop_on_success --out …`) {drawer['time_to_success_s']:g} s, as without"),
        ("results.md", f"opens the door to 60° at {tac['time_to_success_s']:g} s, {tac['cycles']} cycles, "
                       f"slip "
                       f"{tac['max_slip_mm']:.2f} mm"),
        ("results.md", f"`--method servo` at {servo['time_to_success_s']:g} s, "
                       f"slip {servo['max_slip_mm']:.2f} mm"),
        ("limits.md", f"a 0.05 kg front opens (60° at {light['time_to_success_s']:g} s, "
                      f"{light['cycles']} cycles), 0.5 kg reaches {math.degrees(heavy['progress']):.0f}° "
                      f"(SR_W {heavy['sr_w']:.2f}) by "
                      f"{heavy['sim_time_s']:g} s"),
        ("limits.md", "stalls both ways (`stalled` at SR_W " + " / ".join(f"{r['sr_w']:.3f}" for r in tilt)
         + ", " + " / ".join(str(r["cycles"]) for r in tilt) + " cycles)"),
    ]


@pytest.mark.parametrize("page, claim", _sweep_row_claims())
def test_the_sweep_rows_quote_their_committed_records(page, claim):
    assert claim in page_text(page), f"docs/{page} should say: {claim!r}"


def _audit_claims():
    """Sentences an audit found off their records (mended): the servo's camera door now, Tac-Man's
    smoothed-2ζ doors against their ideal times, Tac-Man's robust-suite hours."""
    servo = _latest(SERVO_ROBUST)
    door = next(r for r in servo if r["row"] == "gelsight_mini" and r["scenario"] == "revolute_1")
    ideal = _by_scenario(_records(SERVO_PAPER))["revolute_1"]
    tac = _latest(TACMAN_ROBUST)
    tac_ideal = _by_scenario(_records(TACMAN_PAPER))
    doors = [r for r in tac if r["row"] == "noise_2zeta_smoothed" and r["category"] == "revolute"]
    ratios = [r["time_to_success_s"] / tac_ideal[r["scenario"]]["time_to_success_s"] for r in doors]
    ideal_t = [tac_ideal[r["scenario"]]["time_to_success_s"] for r in doors]
    mine = [r for r in tac if r["method"] == "tacman"]
    assert len(mine) == 624
    took = [r["time_to_success_s"] for r in doors]
    return [
        f"{door['time_to_success_s']:g} s against {ideal['time_to_success_s']:g} s now)",
        f"(the doors take {min(took):g}–{max(took):g} s "
        f"against {min(ideal_t):g}–{max(ideal_t):g} s ideal, "
        f"{min(ratios):.2f}–{max(ratios):.2f}× door by door",
        f"took {sum(r['wall_time_s'] for r in mine) / 3600:.1f} h of episode wall time for its 624 "
        f"({sum(r['sim_time_s'] for r in mine) / 3600:.1f} h simulated",
    ]


@pytest.mark.parametrize("claim", _audit_claims())
def test_the_audited_robustness_sentences_quote_their_records(claim):
    assert claim in page_text("robustness.md"), f"docs/robustness.md should say: {claim!r}"


def _study_lines(name):
    """A study's JSON lines (docs/results/NAME: records without an episode key, read as they are)."""
    lines = (RESULTS / name).read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines if line.strip()]


def _delta0_model_claims():
    """studies.md's reading of the δ0 models against the FEM pad, from slip_station.jsonl and
    fem_slip.jsonl (the table itself is regenerated by tests/test_committed_tables.py)."""
    station = {(r["shear_model"], r["marker_field"], r["block_mu"]): r
               for r in _study_lines("slip_station.jsonl")}
    fem = [r for r in _study_lines("fem_slip.jsonl") if r.get("kind") in ("trial", "fit")]
    fem_fit = {r["plate_mu"]: r for r in fem if r["kind"] == "fit"}
    fem4 = next(r for r in fem if r["kind"] == "trial" and r["plate_mu"] == 0.4 and r["normal_force"] == 4.0)
    layer, rigid = station[("rigid", "layer", 0.4)], station[("rigid", "rigid", 0.4)]

    def err(model):
        return [100 * (station[model + (mu,)]["delta0_fit"] / fem_fit[mu]["delta0_fit"] - 1)
                for mu in (0.4, 0.8)]

    def span(values):
        lo, hi = sorted(abs(v) for v in values)
        return f"{lo:.0f}–{hi:.0f} %"

    l4, r4 = layer["trials"][0], rigid["trials"][0]

    def under(force):  # the layer's ΔN over the FEM's at one normal force (both ran it)
        fem_n = next(r for r in fem
                     if r["kind"] == "trial" and r["plate_mu"] == 0.4 and r["normal_force"] == force)
        mine = next(t for t in layer["trials"] if t["grasp_force"] == force)
        return mine["dN_mean_mm"] / fem_n["dN_mean_mm"]

    assert l4["grasp_force"] == r4["grasp_force"] == 4.0
    return [
        f"The rigid pad reads δ0 {span(err(('rigid', 'rigid')))} below the continuum, the distributed "
        f"pad "
        f"{span(err(('distributed', 'rigid')))} below, the layer field {span(err(('rigid', 'layer')))} above",
        f"{l4['dN_mean_mm']:.3f} mm at 4 N on the μ 0.4 block against the FEM pad's "
        f"{fem4['dN_mean_mm']:.3f} mm "
        f"(the rigid pad's Winkler gel {r4['dN_mean_mm']:.3f} mm), "
        + " and ".join(f"{100 * (1 - under(f)):.0f} %" for f in (8.0, 12.0)) + " under it at 8 and 12 N",
        f"its shear at slip is {100 * (l4['dM_mean_mm'] / fem4['dM_mean_mm'] - 1):.0f} % larger than "
        f"the FEM's "
        f"({l4['dM_mean_mm']:.3f} against {fem4['dM_mean_mm']:.3f} mm at 4 N), and its R² "
        f"({layer['r2']:.2f}, {station[('rigid', 'layer', 0.8)]['r2']:.2f}) is the FEM's kind "
        f"({fem_fit[0.4]['r2']:.2f}, {fem_fit[0.8]['r2']:.2f}",
    ]


@pytest.mark.parametrize("claim", _delta0_model_claims())
def test_the_delta0_models_prose_quotes_its_committed_records(claim):
    assert claim in page_text("studies.md"), f"docs/studies.md should say: {claim!r}"


def test_the_fem_slip_scripts_station_values_are_the_committed_studies():
    # diagrams/fem_slip_test.py stores the station's δ0 beside each FEM fit: they are these records'
    from scripts import load_script

    fst = load_script(ROOT / "diagrams" / "fem_slip_test.py", "fem_slip_test_quoted")
    station = {(r["shear_model"], r["marker_field"], r["block_mu"]): r
               for r in _study_lines("slip_station.jsonl")}
    for mu, values in fst.STATION_DELTA0.items():
        for model, value in values.items():
            assert round(station[(model, "rigid", mu)]["delta0_fit"], 3) == value, (mu, model)


def test_the_slip_test_tables_rows_are_the_committed_studies():
    # studies.md's two slip-test tables (the rigid pad; the rigid and distributed pads): δ0, R² and
    # every per-trial ratio, from docs/results/slip_station.jsonl (a hand copy drifted once: 1.87
    # where the study reads 1.8648)
    text = (RESULTS.parent / "studies.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| ") and "**" in line]
    for r in _study_lines("slip_station.jsonl"):
        if r["marker_field"] != "rigid":
            continue  # the layer field's study is in delta0_models.md, regenerated elsewhere
        fragment = (f"**{r['delta0_fit']:.3f}** | {r['r2']:.3f} |",
                    " ".join(f"{t['ratio']:.2f}" for t in r["trials"]))
        hits = [row for row in rows if fragment[0] in row and row.rstrip(" |").endswith(fragment[1])]
        assert hits, (r["shear_model"], r["block_mu"], fragment)


def test_tacmans_uncapped_camera_run_on_pb5_3_quotes_its_record():
    # robustness.md: the paper's method's PB-5 miss through gelsight_mini is its time cap, not a
    # lost contact: the uncapped run's record against the paper suite's ideal-sensor record
    (r,) = _records("pb5_3_tacman_gelsight_mini_uncapped.jsonl")
    ideal = _by_scenario(_records(TACMAN_PAPER))["pb5_3"]
    assert r["success"] and r["cell"] == {"sensor.profile": "gelsight_mini"}
    t, t_ideal = r["time_to_success_s"], ideal["time_to_success_s"]
    claim = (f"it opens at {t:g} s, {r['cycles']} cycles, slip {r['max_slip_mm']:.2f} mm — "
             f"{t / t_ideal:.2f}× its {t_ideal:g} s on the ideal sensor")
    assert claim in page_text("robustness.md"), claim
    # the same episode as the suite's: capped, the sweep reproduces the suite's record
    (capped,) = _records("pb5_3_tacman_gelsight_mini_capped.jsonl")
    suite = records_by_scenario("eval_robust_sensor_tacman.jsonl", row="gelsight_mini")["pb5_3"]
    for field in ("success", "termination", "sim_time_s", "cycles", "sr_w", "progress"):  # the outcome
        assert capped[field] == suite[field], field
    assert (capped["max_slip_mm"], suite["max_slip_mm"]) == (0.9896, 0.9881)  # the sampled maximum, as quoted
    assert capped["scenario_hash"] == r["scenario_hash"] and capped["sim_time_s"] == 130.0
