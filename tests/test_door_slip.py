"""The servo's slip on a door, run as docs/limits.md quotes it: what it does not depend on
(friction, the pad's mass) and what it does (the pull's speed, the plant step). Deterministic
episodes, so each figure to the page's last digit."""

import json
import re
import statistics
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from doc_pages import page_text
from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode
from tacman_drake.gripper import reference_pad_body_name
from tacman_drake.station import MakeTacManStation, station_info

_SENTENCE = re.compile(r"On `revolute_1` \(`tacman-drake run revolute_1 --method servo --json "
                       r"--stop_on_success` with the flag given; ([0-9.]+) mm as it is\):(.*?)\. So it")
_FLAG = re.compile(r"`(--set [^`=]+=[^`]+|--time_step [0-9.]+)`[^`]*? ([0-9.]+) mm")
_SLOW = re.compile(r"`--set servo.max_speed=0.05` [0-9.]+ mm \(([0-9.]+) s against ([0-9.]+) s\)")


def _servo(name, overlays=()):
    return run_episode(load_scenario(name, overlays=list(overlays)), "servo", stop_on_success=True)


def _claims():
    m = _SENTENCE.search(page_text("limits.md"))
    assert m, "docs/limits.md should quote revolute_1's slip with its flags"
    claims = [("", float(m.group(1)))] + [(f, float(v)) for f, v in _FLAG.findall(m.group(2))]
    assert len(claims) == 7, claims
    return claims


def test_the_page_quotes_the_flags_it_says():
    flags = [f for f, _ in _claims()]
    assert "--set gripper.gel.mu=1.6" in flags and "--time_step 0.0015" in flags


@pytest.mark.parametrize("index", range(7))
def test_revolute_1_slips_as_the_page_says(index):
    flag, slip = _claims()[index]
    overlays = []
    if flag.startswith("--set "):
        overlays = [flag[len("--set "):]]
    elif flag.startswith("--time_step "):
        overlays = [{"plant_config.time_step": float(flag.split()[1])}]
    r = _servo("revolute_1", overlays)
    assert r["success"], r
    assert r["max_slip_mm"] == pytest.approx(slip, abs=0.005), (flag, r["max_slip_mm"])
    times = {"--set servo.max_speed=0.05": 1, "": 2}  # "(6.55 s against 3.45 s)", the page says
    if flag in times:
        m = _SLOW.search(page_text("limits.md"))
        assert m and r["time_to_success_s"] == pytest.approx(float(m.group(times[flag])), abs=0.025)


def test_the_doors_are_the_servo_paper_suites_largest_slip():
    text = page_text("limits.md")
    m = re.search(r"`docs/results/(eval_paper_servo_\w+\.jsonl)`: the doors ([0-9.]+) mm median, every "
                  r"other category ([0-9.]+) mm at most", text)
    assert m, "docs/limits.md should quote the paper suite's door slip"
    path = Path(__file__).resolve().parents[1] / "docs" / "results" / m.group(1)
    records = [json.loads(line) for line in path.read_text().splitlines()]
    doors = [r["max_slip_mm"] for r in records if r["category"] == "revolute"]
    others = [r["max_slip_mm"] for r in records if r["category"] != "revolute"]
    assert len(doors) == 25 and len(others) == 125
    assert round(statistics.median(doors), 2) == float(m.group(2))
    assert round(max(others), 2) == float(m.group(3))


def test_revolute_14_slips_less_at_a_finer_step_as_the_page_says():
    m = re.search(r"slips ([0-9.]+) mm at the default 3 ms step, ([0-9.]+) mm at 2 ms and ([0-9.]+) mm "
                  r"at 1\.5 ms", page_text("limits.md"))
    assert m, "docs/limits.md should quote revolute_14's step sweep"
    for step, slip in zip((0.003, 0.002, 0.0015), map(float, m.groups())):
        r = _servo("revolute_14", [{"plant_config.time_step": step}])
        assert r["success"] and r["max_slip_mm"] == pytest.approx(slip, abs=0.005), (step, r["max_slip_mm"])


def test_the_servo_speed_cap_sweep_is_as_the_page_says():
    text = page_text("limits.md")
    m = re.search(r"at 0\.2 m/s the drawer opens in ([0-9.]+) s instead of ([0-9.]+), but `revolute_1` slips "
                  r"([0-9.]+) mm \(([0-9.]+)\), and `pb3_1` / `pb4_0` gain ([0-9.]+) / ([0-9.]+) s "
                  r"with ΔN up to ([0-9.]+) / ([0-9.]+) mm \(([0-9.]+) / ([0-9.]+) at 0\.12 m/s", text)
    assert m, "docs/limits.md should quote the servo.max_speed sweep"
    q = list(map(float, m.groups()))
    fast = {n: _servo(n, ["servo.max_speed=0.2"]) for n in ("drawer", "revolute_1", "pb3_1", "pb4_0")}
    slow = {n: _servo(n) for n in ("drawer", "pb3_1", "pb4_0")}  # revolute_1's is the first test's
    assert fast["drawer"]["time_to_success_s"] == pytest.approx(q[0], abs=0.025)
    assert slow["drawer"]["time_to_success_s"] == pytest.approx(q[1], abs=0.025)
    assert fast["revolute_1"]["max_slip_mm"] == pytest.approx(q[2], abs=0.005)
    assert q[3] == _claims()[0][1]  # revolute_1 at 0.12 m/s: "1.27 mm as it is"
    for k, name in enumerate(("pb3_1", "pb4_0")):
        gain = slow[name]["time_to_success_s"] - fast[name]["time_to_success_s"]
        assert gain == pytest.approx(q[4 + k], abs=0.05), (name, gain)
        assert fast[name]["max_dN_mm"] == pytest.approx(q[6 + k], abs=0.005)
        assert slow[name]["max_dN_mm"] == pytest.approx(q[8 + k], abs=0.005)


class _SinkingGrasp(LeafSystem):
    """The grasp pose held, then lowered along world z at ``rate`` (m/s) from ``t0`` (s); the
    grasp force F (N per pad) ramped in over T (s)."""

    def __init__(self, X_WG0, force, ramp_time, t0, rate):
        super().__init__()
        self._X, self._F, self._T, self._t0, self._rate = X_WG0, force, ramp_time, t0, rate
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       self._pose)
        self.DeclareVectorOutputPort("grasp_force", 1, self._force)

    def _pose(self, context, output):
        dz = self._rate * max(0.0, context.get_time() - self._t0)
        output.set_value(RigidTransform([0.0, 0.0, -dz]) @ self._X)

    def _force(self, context, output):
        output.SetFromVector([self._F * min(1.0, context.get_time() / self._T)])


def test_a_resting_grasp_holds_the_bar_against_its_command_sinking():
    """The contrast limits.md draws: at rest the door's grasp holds along the bar. The grasp
    frame lowered 1 mm in 2 s, the pad's shear joint takes it (k_s·0.5 mm = 2.5 N at least)
    and the handle moves less than a tenth of it along the pad."""
    scenario = load_scenario("revolute_1")
    station = MakeTacManStation(scenario, sensors=False)
    info = station_info(station)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    t0 = scenario.grasp.ramp_time + scenario.grasp.settle_time
    source = builder.AddNamedSystem("source", _SinkingGrasp(info.X_WG0, scenario.grasp.force,
                                                            scenario.grasp.ramp_time, t0, 0.5e-3))
    builder.Connect(source.GetOutputPort("X_WG_command"), station.GetInputPort("X_WG_command"))
    builder.Connect(source.GetOutputPort("grasp_force"), station.GetInputPort("grasp_force"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    pad = plant.GetBodyByName(reference_pad_body_name(scenario.gel, "left"), info.gripper)
    finger = plant.GetBodyByName("left_finger", info.gripper)
    handle = plant.GetBodyByName("handle", info.object_instance)

    def in_pad(body):
        return plant.EvalBodyPoseInWorld(plant_context, pad).inverse() @ \
            plant.EvalBodyPoseInWorld(plant_context, body).translation()

    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(t0)
    handle0, finger0 = in_pad(handle), in_pad(finger)
    simulator.AdvanceTo(t0 + 2.0)
    slid = np.linalg.norm((in_pad(handle) - handle0)[1:])
    sheared = np.linalg.norm((in_pad(finger) - finger0)[1:])
    m = re.search(r"the pad's shear joint takes ([0-9.]+) mm of it \(([0-9.]+) N\) and the handle moves "
                  r"([0-9.]+) mm along the pad", page_text("limits.md"))
    assert m, "docs/limits.md should quote the resting grasp"
    assert round(sheared * 1e3, 2) == float(m.group(1)) and sheared > 0.5e-3, sheared
    assert round(sheared * scenario.gel.shear_stiffness, 1) == float(m.group(2))
    assert round(slid * 1e3, 2) == float(m.group(3)) and slid < 0.1e-3, slid


def test_the_true_model_followed_slips_as_the_page_says():
    """limits.md: following the kinematic model exactly (the pre-planned baseline with no prior
    error), revolute_1's slip is what the page says: less than half the servo's."""
    m = re.search(r"`tacman-drake run revolute_1 --method preplanned --set run.prior_xi_std=0 --json "
                  r"--stop_on_success`\) the slip is ([0-9.]+) mm", page_text("limits.md"))
    assert m, "docs/limits.md should quote the pre-planned baseline's slip on revolute_1"
    r = run_episode(load_scenario("revolute_1", overlays=["run.prior_xi_std=0"]), "preplanned",
                    stop_on_success=True)
    assert r["success"] and r["max_slip_mm"] == pytest.approx(float(m.group(1)), abs=0.005), r["max_slip_mm"]
