"""Tests for tacman_drake.station (MakeTacManStation) and one closed-loop episode.

Run: make test   (or: .venv/bin/python -m pytest \
    tests/test_station.py -q)

Expensive builds and simulations live in module-scoped fixtures; the whole file takes ≈ 10–15 s
(the episode is most of it).
"""

import dataclasses
import re

import numpy as np
import pytest
from pydrake.geometry import QueryObject
from pydrake.math import RigidTransform
from pydrake.multibody.plant import ContactResults
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource
from pydrake.common.value import AbstractValue

from tacman_drake.evaluation import run_episode
from tacman_drake.objects import FRONT_KINDS, OBJECT_KINDS, ObjectParams, joint_name
from tacman_drake.scenario import Scenario
from tacman_drake.catalog import load_scenario
from tacman_drake.station import MakeTacManStation, StationInfo, station_info

from doc_pages import DOCS, table_cells

N_MARKERS = 49
CONTACT_EPSILON = 0.25e-3  # m, ΔN threshold of a marker "in contact"
SIDES = ("left", "right")


def _all_state(context) -> np.ndarray:
    parts = [context.get_continuous_state_vector().CopyToVector()]
    parts += [context.get_discrete_state(i).value() for i in range(context.num_discrete_state_groups())]
    return np.concatenate(parts)


def _position_error(X_a: RigidTransform, X_b: RigidTransform) -> float:
    return float(np.linalg.norm(X_a.translation() - X_b.translation()))


def _angle_error(X_a: RigidTransform, X_b: RigidTransform) -> float:
    return float(X_a.rotation().InvertAndCompose(X_b.rotation()).ToAngleAxis().angle())


def _markers(station, station_context, side) -> np.ndarray:
    return station.GetOutputPort(f"markers_{side}").Eval(station_context).reshape(-1, 3).copy()


class ForceRamp(LeafSystem):
    """grasp_force(t) = F·min(1, t/T)."""

    def __init__(self, force: float, ramp_time: float):
        super().__init__()
        self._F, self._T = float(force), float(ramp_time)
        self.DeclareVectorOutputPort("grasp_force", 1, self._calc)

    def _calc(self, context, output):
        t = context.get_time()
        output.SetFromVector([self._F * (min(1.0, t / self._T) if self._T > 0 else 1.0)])


# ---------------------------------------------------------------------------
# Fixtures.


@pytest.fixture(scope="module")
def drawer_station():
    scenario = load_scenario("drawer")
    station = MakeTacManStation(scenario)
    info = station_info(station)
    return scenario, station, info


STATION_KINDS = [k for k in OBJECT_KINDS if k != "playboard"]


@pytest.fixture(scope="module")
def resting_stations():
    """Every front-mounted object kind, simulated 0.2 s with the command held at X_WG0 and no
    grasp force (the playboard needs its own arm placement: tests/test_playboard_station.py)."""
    out = {}
    for kind in STATION_KINDS:
        scenario = dataclasses.replace(Scenario(), name=kind, object=ObjectParams(kind=kind))
        station = MakeTacManStation(scenario)
        info = station_info(station)
        context = station.CreateDefaultContext()
        station.GetInputPort("X_WG_command").FixValue(context, info.X_WG0)
        station.GetInputPort("grasp_force").FixValue(context, [0.0])
        simulator = Simulator(station, context)
        simulator.Initialize()
        X_WG_start = station.GetOutputPort("X_WG_measured").Eval(context)
        simulator.AdvanceTo(0.2)
        out[kind] = dict(scenario=scenario, station=station, info=info, context=context,
                         X_WG_start=X_WG_start)
    return out


@pytest.fixture(scope="module")
def grasp():
    """Drawer: command held at X_WG0, grasp force ramped; settled readings + 1 s at rest."""
    scenario = load_scenario("drawer")
    station = MakeTacManStation(scenario)
    info = station_info(station)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    ramp = builder.AddNamedSystem("ramp", ForceRamp(scenario.grasp.force, scenario.grasp.ramp_time))
    hold = builder.AddNamedSystem("hold", ConstantValueSource(AbstractValue.Make(info.X_WG0)))
    builder.Connect(ramp.get_output_port(), station.GetInputPort("grasp_force"))
    builder.Connect(hold.get_output_port(), station.GetInputPort("X_WG_command"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    station_context = station.GetMyContextFromRoot(context)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    t_settled = scenario.grasp.ramp_time + scenario.grasp.settle_time
    simulator.AdvanceTo(t_settled)
    settled = {side: _markers(station, station_context, side) for side in SIDES}
    pressure = {side: station.GetOutputPort(f"pressure_{side}").Eval(station_context).copy()
                for side in SIDES}
    contacts = station.GetOutputPort("contact_results").Eval(station_context)
    n_hydro = contacts.num_hydroelastic_contacts()
    X_WG_settled = station.GetOutputPort("X_WG_measured").Eval(station_context)
    samples = {side: [] for side in SIDES}
    for k in range(1, 101):  # 1.0 s, every 10 ms
        simulator.AdvanceTo(t_settled + 0.01 * k)
        for side in SIDES:
            samples[side].append(_markers(station, station_context, side))
    return dict(scenario=scenario, station=station, info=info, settled=settled, pressure=pressure,
                n_hydro=n_hydro, X_WG_settled=X_WG_settled,
                samples={side: np.array(v) for side, v in samples.items()},
                final_state=_all_state(context))


@pytest.fixture(scope="module")
def episode():
    return run_episode(load_scenario("drawer"), "preplanned")


# ---------------------------------------------------------------------------
# Structure.


def test_return_types(drawer_station):
    scenario, station, info = drawer_station
    assert isinstance(station, Diagram)
    assert isinstance(info, StationInfo)
    assert isinstance(info.X_WG0, RigidTransform)
    assert info.q_arm0.shape == (7,)
    assert np.all(np.isfinite(info.q_arm0))
    assert info.finger_q0 == pytest.approx(scenario.object.handle.height / 2 + scenario.grasp.clearance)
    # the start grasp read back is where the plant's default configuration puts G (IK solved)
    plant = station.GetSubsystemByName("plant")
    X_WG = plant.CalcRelativeTransform(plant.CreateDefaultContext(), plant.world_frame(),
                                       plant.GetFrameByName("grasp_frame", info.gripper))
    assert np.allclose(X_WG.translation(), info.X_WG0.translation(), atol=1e-4)
    assert plant.GetModelInstanceName(info.object_instance) == f"object::{scenario.object.kind}"


def test_station_name_and_subsystems(drawer_station):
    _, station, _ = drawer_station
    assert station.get_name() == "station"
    for name in ("plant", "scene_graph", "gelsight_left", "gelsight_right"):
        assert station.HasSubsystemNamed(name), name


def test_input_ports(drawer_station):
    _, station, _ = drawer_station
    names = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    assert names == {"X_WG_command", "grasp_force"}
    assert station.GetInputPort("grasp_force").size() == 1


def test_output_ports(drawer_station):
    _, station, _ = drawer_station
    names = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    expected = {"markers_left", "markers_right", "pressure_left", "pressure_right", "X_GS_left",
                "X_GS_right", "X_WG_measured", "arm_state", "contact_results", "body_poses",
                "plant_state", "query_object"}
    assert expected <= names, expected - names
    for side in SIDES:
        assert station.GetOutputPort(f"markers_{side}").size() == 3 * N_MARKERS
        assert station.GetOutputPort(f"pressure_{side}").size() == N_MARKERS
    assert station.GetOutputPort("arm_state").size() == 14


def test_output_values_have_the_right_types(drawer_station):
    _, station, info = drawer_station
    context = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(context, info.X_WG0)
    station.GetInputPort("grasp_force").FixValue(context, [0.0])
    plant = station.GetSubsystemByName("plant")
    assert isinstance(station.GetOutputPort("X_WG_measured").Eval(context), RigidTransform)
    assert isinstance(station.GetOutputPort("X_GS_left").Eval(context), RigidTransform)
    assert isinstance(station.GetOutputPort("contact_results").Eval(context), ContactResults)
    assert isinstance(station.GetOutputPort("query_object").Eval(context), QueryObject)
    poses = station.GetOutputPort("body_poses").Eval(context)
    assert len(poses) == plant.num_bodies()
    assert station.GetOutputPort("plant_state").size() == plant.num_multibody_states()
    arm_state = station.GetOutputPort("arm_state").Eval(context)
    np.testing.assert_allclose(arm_state[:7], info.q_arm0, atol=1e-12)
    np.testing.assert_allclose(arm_state[7:], 0.0, atol=1e-12)


def test_invalid_scenario_is_rejected():
    bad = Scenario()
    bad.plant_config.time_step = 0.0
    with pytest.raises(ValueError, match="time_step"):
        MakeTacManStation(bad)


# ---------------------------------------------------------------------------
# Start state.


def test_arm_starts_at_X_WG0(drawer_station):
    _, station, info = drawer_station
    context = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(context, info.X_WG0)
    station.GetInputPort("grasp_force").FixValue(context, [0.0])
    X_WG = station.GetOutputPort("X_WG_measured").Eval(context)
    assert _position_error(X_WG, info.X_WG0) < 1e-5
    assert _angle_error(X_WG, info.X_WG0) < 1e-4


def test_sensors_start_undeformed(drawer_station):
    scenario, station, info = drawer_station
    context = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(context, info.X_WG0)
    station.GetInputPort("grasp_force").FixValue(context, [0.0])
    Simulator(station, context).Initialize()
    rest = scenario.gel.marker_positions()
    for side in SIDES:
        np.testing.assert_allclose(_markers(station, context, side), rest, atol=1e-9)
        np.testing.assert_allclose(station.GetOutputPort(f"pressure_{side}").Eval(context), 0.0)
        X_GS = station.GetOutputPort(f"X_GS_{side}").Eval(context)
        # S sits on the gel face, finger_q0 from G along the closing axis (left on +x of G), its
        # x along the pad normal into the gel, i.e. away from G.
        sign = 1.0 if side == "left" else -1.0
        np.testing.assert_allclose(X_GS.translation(), [sign * info.finger_q0, 0, 0], atol=1e-9)
        np.testing.assert_allclose(X_GS.rotation().col(0), [sign, 0, 0], atol=1e-9)


@pytest.mark.parametrize("kind", STATION_KINDS)
def test_every_object_kind_rests(resting_stations, kind):
    r = resting_stations[kind]
    station, context, info = r["station"], r["context"], r["info"]
    assert context.get_time() == pytest.approx(0.2)
    assert np.all(np.isfinite(_all_state(context)))
    assert _position_error(r["X_WG_start"], info.X_WG0) < 1e-5
    X_WG = station.GetOutputPort("X_WG_measured").Eval(context)
    assert _position_error(X_WG, info.X_WG0) < 2e-3
    # no grasp force: the pads stay clear of the handle
    for side in SIDES:
        assert _markers(station, context, side)[:, 0].max() < CONTACT_EPSILON
    # the object stays closed
    plant = station.GetSubsystemByName("plant")
    joint = plant.GetJointByName(joint_name(kind), info.object_instance)
    assert abs(joint.GetOnePosition(plant.GetMyContextFromRoot(context))) < 1e-3


def test_object_kinds_share_the_default_grasp_pose(resting_stations):
    # the four fronts of Fig. 7 share the same default front, so the handle (and X_WG0) is the same
    poses = [resting_stations[kind]["info"].X_WG0 for kind in FRONT_KINDS]
    for X in poses[1:]:
        assert _position_error(X, poses[0]) < 1e-9


# ---------------------------------------------------------------------------
# Grasp: the physics acceptance test.


@pytest.mark.parametrize("side", SIDES)
def test_grasp_contact_patch(grasp, side):
    m = grasp["settled"][side]
    dN = m[:, 0]
    in_contact = dN >= CONTACT_EPSILON
    assert in_contact.sum() >= 8, f"{side}: only {in_contact.sum()} markers in contact"
    yz = m[in_contact, 1:] - m[in_contact, 1:].mean(axis=0)
    sv = np.linalg.svd(yz, compute_uv=False)
    assert np.linalg.matrix_rank(yz, tol=1e-4) == 2
    assert sv.min() > 1e-3, f"{side}: contact markers nearly collinear (σ = {sv})"
    assert np.all(dN >= 0.0)
    # README: ΔN_max = 0.92 / 0.95 mm (left / right) at the default 16 N (deterministic: pinned to the
    # quoted digits). The uniform layer's F·H/(E·A) over the bar's 15 × 24 mm face gives 0.889 mm;
    # the pads read 3 % and 6 % more, so they are held within 7 % of the analytic value too.
    gel, force = grasp["scenario"].gel, grasp["scenario"].grasp.force
    analytic = force * gel.thickness / (gel.hydroelastic_modulus * 0.015 * 0.024)
    assert analytic == pytest.approx(0.889e-3, abs=1e-6)
    quoted = {"left": 0.92e-3, "right": 0.95e-3}[side]
    assert dN.max() == pytest.approx(quoted, abs=0.005e-3), f"{side}: max ΔN = {dN.max() * 1e3:.4f} mm"
    assert dN.max() == pytest.approx(analytic, rel=0.07)


@pytest.mark.parametrize("side", SIDES)
def test_grasp_pressure_matches_indentation(grasp, side):
    gel = grasp["scenario"].gel
    dN = grasp["settled"][side][:, 0]
    p = grasp["pressure"][side]
    in_contact = dN >= CONTACT_EPSILON
    assert np.all(p[in_contact] > 0)
    # Drake's box pressure field: p = E·d/H under the face
    np.testing.assert_allclose(p[in_contact], gel.hydroelastic_modulus * dN[in_contact] / gel.thickness,
                               rtol=0.05)
    assert np.all(p[dN == 0] == 0)


def test_grasp_both_pads_touch_and_arm_holds(grasp):
    assert grasp["n_hydro"] >= 2
    assert _position_error(grasp["X_WG_settled"], grasp["info"].X_WG0) < 2e-3
    assert np.all(np.isfinite(grasp["final_state"]))


@pytest.mark.parametrize("side", SIDES)
def test_grasp_markers_at_rest_do_not_jitter(grasp, side):
    a = grasp["samples"][side]  # (100, 49, 3)
    assert a.shape == (100, N_MARKERS, 3)
    assert np.all(np.isfinite(a))
    spread = a.max(axis=0) - a.min(axis=0)
    assert spread.max() < 0.05e-3, f"{side}: marker jitter {spread.max() * 1e3:.4f} mm"
    # still grasped at the end
    assert (a[-1, :, 0] >= CONTACT_EPSILON).sum() >= 8


# ---------------------------------------------------------------------------
# Closed loop: one real pre-planned episode on the drawer.

RECORD_KEYS = {"scenario", "method", "seed", "success", "sr_w", "progress", "target", "sim_time_s",
               "wall_time_s", "rtf", "termination", "initial_contact"}


def test_preplanned_drawer_episode(episode):
    r = episode
    assert RECORD_KEYS <= set(r), RECORD_KEYS - set(r)
    assert r["scenario"] == "drawer"
    assert r["method"] == "preplanned"
    assert r["seed"] == 0
    assert r["success"] is True
    # results.md's row, as `tacman-drake run drawer --method preplanned --json` gives it:
    # deterministic, so to its quoted digits (the record's progress is rounded to 10 µm)
    row = table_cells("results.md", "drawer, pre-planned on the true axis")[2]
    opened, slip = re.search(r"success; (\d+) mm, max pad slip ([0-9.]+) mm", row).groups()
    assert round(1e3 * r["progress"]) == int(opened) and round(r["max_slip_mm"], 2) == float(slip), r
    assert r["target"] == pytest.approx(0.25)
    assert r["sr_w"] == pytest.approx(1.0)
    assert r["termination"] == "completed"
    assert 0 < r["sim_time_s"] <= load_scenario("drawer").run.simulation_time
    assert r["wall_time_s"] > 0 and r["rtf"] > 0
    ic = r["initial_contact"]
    assert {"n_markers_left", "n_markers_right", "dN_max_mm"} <= set(ic)
    assert ic["n_markers_left"] >= 8 and ic["n_markers_right"] >= 8
    assert 0.6 <= ic["dN_max_mm"] <= 1.4  # (the grasp's physical range; the record pins it below)
    assert (ic["n_markers_left"], ic["n_markers_right"], ic["dN_max_mm"]) == (35, 35, 0.9464), ic


def test_unknown_method_is_rejected():
    with pytest.raises(ValueError, match="unknown method"):
        run_episode(load_scenario("drawer"), "teleport")


def test_monitor_sees_every_sample_and_the_state_the_record_reports():
    from tacman_drake.evaluation import MONITOR_PERIOD, EpisodeView
    from tacman_drake.objects import ObjectKinematics

    scenario = load_scenario("drawer")
    seen = []

    def monitor(t, view):
        assert isinstance(view, EpisodeView)
        q = view.plant.GetPositions(view.plant_context, view.info.object_instance)
        seen.append((t, view.context.get_time(), q.copy()))

    record = run_episode(scenario, "preplanned", simulation_time=0.2, monitor=monitor)
    times = [t for t, _, _ in seen]
    assert times == pytest.approx([0.0] + [MONITOR_PERIOD * k for k in range(1, 5)])
    assert [c for _, c, _ in seen] == pytest.approx(times)  # the context is at the sample's time
    assert ObjectKinematics(scenario.object).progress(seen[-1][2]) == pytest.approx(record["progress"],
                                                                                   abs=1e-5)


def test_the_architecture_page_lists_every_station_port(drawer_station):
    # docs/architecture.md's port table names every port a user can connect (a user wiring a
    # method by hand learns its inputs there: the frame stamps were missing once).
    _, station, _ = drawer_station
    text = (DOCS / "architecture.md").read_text(encoding="utf-8")
    table = "\n".join(line for line in text.splitlines() if line.startswith("| `"))
    listed = set(re.findall(r"`([A-Za-z_]+)`", table))
    ports = ({station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
             | {station.get_input_port(i).get_name() for i in range(station.num_input_ports())})
    assert ports <= listed, sorted(ports - listed)
