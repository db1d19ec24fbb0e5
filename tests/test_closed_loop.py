"""Closed loop in CI, short but real: Tac-Man opens the drawer and the door, judged by ground truth.

One TacManParams object — the same preliminary direction, the same Table I values — drives both;
nothing is tuned per object. Each episode ends as soon as ground truth passes the threshold.

The README's headline numbers (its Experiments table) are pinned here at the accuracy it quotes
them: the simulation is deterministic, so a time is the evaluator's 50 ms sample exactly, cycles
exactly, slips and errors to half a unit of the last quoted digit.
"""

import copy
import math
import re

import pytest

from tacman_drake.controller import TacManParams
from tacman_drake.evaluation import run_episode
from tacman_drake.catalog import load_scenario
from doc_pages import table_cells

PARAMS = TacManParams()
PARAMS_BEFORE = copy.deepcopy(PARAMS)


def _episode(name):
    scenario = load_scenario(name)
    scenario.controller = PARAMS
    return run_episode(scenario, "tacman", stop_on_success=True)


@pytest.fixture(scope="module")
def drawer():
    return _episode("drawer")


@pytest.fixture(scope="module")
def door():
    return _episode("cabinet_left")


def _sample(t):
    return pytest.approx(t, abs=1e-6)  # one evaluation sample (50 ms): times are its multiples


def test_drawer_opens_250_mm(drawer):
    assert drawer["success"], drawer
    assert drawer["progress"] >= 0.25
    assert drawer["termination"] == "success"
    # README: 250 mm at 13.25 s, max pad slip 0.09 mm (no recovery needed on the straight pull)
    assert drawer["time_to_success_s"] == _sample(13.25), drawer
    assert drawer["cycles"] == 0
    assert drawer["max_slip_mm"] == pytest.approx(0.09, abs=0.005), drawer


def test_door_opens_60_degrees(door):
    assert door["success"], door
    assert door["progress"] >= math.radians(60)
    # README: 60° at 28.45 s, 45 cycles (straight pulling alone cannot follow the arc), slip 0.37 mm
    assert door["time_to_success_s"] == _sample(28.45), door
    assert door["cycles"] == 45
    assert door["max_slip_mm"] == pytest.approx(0.37, abs=0.005), door


@pytest.mark.pin
def test_direction_adaptation_saves_three_quarters_of_the_door_cycles(door):
    # README, Experiments: with the paper's fixed r the door needs 181 cycles and 64.3 s (slip 0.67 mm)
    # against 45 cycles and 28.45 s with r adapted (above).
    fixed = run_episode(load_scenario("cabinet_left_fixed_r"), "tacman", stop_on_success=True)
    assert fixed["success"], fixed
    assert fixed["time_to_success_s"] == _sample(64.3), fixed
    assert fixed["cycles"] == 181
    assert fixed["max_slip_mm"] == pytest.approx(0.67, abs=0.005), fixed
    assert door["cycles"] < fixed["cycles"] / 4


@pytest.mark.parametrize("which", ["drawer", "door"])
def test_no_pad_slip_over_1_mm(which, request):
    record = request.getfixturevalue(which)
    assert record["max_slip_mm"] < 1.0, record


def test_same_controller_parameters_for_both(drawer, door):
    assert drawer["success"] and door["success"]
    assert PARAMS == PARAMS_BEFORE  # nothing was adapted into the shared parameters


# -- the continuous servo: the same station, the same §III bounds, its own gains ------------------

SERVO_TARGETS = {  # issue 10's targets: time to success, s (simulated, from the first squeeze)
    "drawer": 3.0, "cabinet_left": 6.0, "cabinet_bottom": 10.0}
# README, Experiments: time to success (s), max pad slip (mm), axis error (°), radius error (mm)
SERVO_README = {
    "drawer": (2.8, 0.10, 0.009, None),
    "cabinet_left": (3.3, 0.82, 0.0, 203.54 - 203.96),
    "cabinet_bottom": (3.3, 1.05, 0.03, -0.65),  # the bottom door's pull holds its weight
}
AXIS_TOLERANCE_DEG = {"drawer": 5e-4, "cabinet_left": 5e-4, "cabinet_bottom": 5e-3}  # half the last digit


@pytest.fixture(scope="module", params=sorted(SERVO_TARGETS))
def servo_episode(request):
    name = request.param
    return name, run_episode(load_scenario(name), "servo", stop_on_success=True)


def test_servo_opens_within_its_time_target(servo_episode):
    name, record = servo_episode
    assert record["success"], record
    assert record["termination"] == "success"
    assert record["time_to_success_s"] <= SERVO_TARGETS[name], record
    time, slip, _, _ = SERVO_README[name]
    assert record["time_to_success_s"] == _sample(time), record
    assert record["max_slip_mm"] == pytest.approx(slip, abs=0.005), record
    assert record["cycles"] == 0  # no execute/recover alternation


def test_servo_articulation_estimate_matches_ground_truth(servo_episode):
    name, record = servo_episode
    est = record["articulation"]
    assert est["kind_correct"], est
    _, _, axis_deg, radius_mm = SERVO_README[name]
    assert est["axis_error_deg"] == pytest.approx(axis_deg, abs=AXIS_TOLERANCE_DEG[name]), est
    if est["true_kind"] == "revolute":
        assert est["radius_error_mm"] == pytest.approx(radius_mm, abs=0.005), est  # its last digit


def test_servo_stops_by_itself_at_the_end_of_travel():
    # Without stop_on_success the drawer runs into its 350 mm stop: the servo must end the episode
    # itself (handle_stopped) within 2 s of the handle stopping, far before the 60 s cap.
    scenario = load_scenario("drawer")
    record = run_episode(scenario, "servo", simulation_time=8.0)
    assert record["termination"] == "handle_stopped", record
    assert record["progress"] == pytest.approx(scenario.object.travel, abs=0.005)
    # At 0.12 m/s the stroke ends ≈ 0.6 + 0.35/0.12 ≈ 3.6 s in; the stop is declared ≤ 2 s later.
    assert record["sim_time_s"] <= 0.6 + scenario.object.travel / scenario.servo.max_speed + 0.5 + 2.0


def test_records_carry_code_versions_and_the_scenario_hash():
    import subprocess
    from pathlib import Path

    scenario = load_scenario("drawer")
    a = run_episode(scenario, "servo", simulation_time=0.1)
    scenario.object.joint_damping = 3.0
    b = run_episode(scenario, "servo", simulation_time=0.1)
    root = Path(__file__).resolve().parents[1]
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:  # a checkout (CI's fresh clone): the record names its commit
        assert a["git_commit"].split("+")[0] == head.stdout.strip()
    assert a["drake_version"].startswith("1.51") and a["package_version"] != "unknown"
    assert len(a["scenario_hash"]) == 16 and a["scenario_hash"] != b["scenario_hash"]
    assert a["ik_holds"] == 0


# -- docs/results.md's single runs of the servo on the §IV objects, as the page quotes them -------

def _results_row(label):
    """The result cell of docs/results.md's row ``label`` (label | command | result)."""
    return table_cells("results.md", label)[2]


def _section_iv_claims():
    """(name, time s, slip mm, axis error ° or None, |radius error| mm or None) per object of the
    row "the §IV objects, servo"."""
    claims = []
    for segment in _results_row("the §IV objects, servo").split("; `"):
        name = re.match(r"\s*`?([a-z_]+)`", segment).group(1)
        time = float(re.search(r"([0-9.]+) s\b", segment).group(1))
        slip = float(re.search(r"slip ([0-9.]+) mm", segment).group(1))
        axis = re.search(r"([0-9.]+)° / (?:radius )?([0-9.]+) mm", segment)
        claims.append((name, time, slip, *(map(float, axis.groups()) if axis else (None, None))))
    assert [c[0] for c in claims] == ["microwave", "off_axis_door", "ice_machine", "vise"], claims
    return claims


@pytest.mark.parametrize("claim", _section_iv_claims(), ids=lambda c: c[0])
def test_the_servo_on_the_section_iv_objects_as_results_md_quotes_it(claim):
    name, time, slip, axis_deg, radius_mm = claim
    record = run_episode(load_scenario(name), "servo", stop_on_success=True, simulation_time=30.0)
    assert record["success"] and record["time_to_success_s"] == _sample(time), record
    assert record["max_slip_mm"] == pytest.approx(slip, abs=0.005), record
    if axis_deg is not None:
        est = record["articulation"]
        assert est["axis_error_deg"] == pytest.approx(axis_deg, abs=0.005), est
        assert abs(est["radius_error_mm"]) == pytest.approx(radius_mm, abs=0.005), est


def test_the_servo_right_door_reach_limit_as_results_md_quotes_it():
    cell = _results_row("right door from the default placement, servo")
    m = re.search(r"`reach_limit` at ([0-9.]+) s, ([0-9.]+)°, after ([0-9]+) differential-IK holds", cell)
    assert m, cell
    record = run_episode(load_scenario("cabinet_right"), "servo", stop_on_success=True, simulation_time=30.0)
    assert record["termination"] == "reach_limit", record
    assert record["sim_time_s"] == _sample(float(m.group(1))), record
    assert math.degrees(record["progress"]) == pytest.approx(float(m.group(2)), abs=0.05), record
    assert record["ik_holds"] == int(m.group(3)), record
    # SR_W of a failure is its progress over the target (a success's is 1): the only failed
    # episode here whose SR_W is checked, 46.5° of 60°
    assert not record["success"] and record["sr_w"] == round(record["progress"] / record["target"], 4)
    assert 0.7 < record["sr_w"] < 0.8, record
