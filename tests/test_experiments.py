"""The §IV experiment scripts (diagrams/ambiguous_priors.py, imperfect_priors.py,
unknown_priors.py, obsolescent_priors.py, imperfect_grasp.py) and the sliding base mount they
rely on.

Each script is run once per session from a subprocess with a tiny ``--simulation_time`` (1–2 s
of simulation, a subset of its cases) into a temporary folder: exit status 0, every output
present and parseable (results.jsonl / .json / .md, one log per episode, the figure), and one
physical or geometric check per script whose expected value is computed here, by hand, from
the geometry — not read back from the code under test. ≈ 60 s on 2 cores in all.

Run: make test   (or: MPLBACKEND=Agg python -m pytest tests/test_experiments.py -q)
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(script: str, out: Path, *args, expect: int = 0) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")  # no PYTHONPATH: the scripts import the installed package only
    proc = subprocess.run([sys.executable, str(ROOT / "diagrams" / script), "--out", str(out), *args],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == expect, f"{script} exit {proc.returncode}\n{proc.stdout}\n{proc.stderr[-3000:]}"
    return proc


def _outputs(out: Path, experiment: str, n_episodes: int) -> dict:
    """Checks the results folder's files and returns results.json."""
    lines = (out / "results.jsonl").read_text().splitlines()
    records = [json.loads(x) for x in lines]
    assert len(records) == n_episodes
    res = json.loads((out / "results.json").read_text())
    assert res["experiment"] == experiment and len(res["cases"]) == n_episodes
    assert (out / "results.md").read_text().count("\n|") >= n_episodes + 1
    png = out / f"{experiment}.png"
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000
    for r in res["cases"]:
        assert r["termination"] != "error", r
        with np.load(out / "logs" / f"{r['case']}.npz") as log:
            assert log["t"].size >= 10 and np.all(np.isfinite(log["q_object"]))
    assert not list(out.rglob(".*.tmp")), "a temporary file was left behind"
    return res


def _by_case(res) -> dict:
    return {r["case"]: r for r in res["cases"]}


RUNS = {
    "ambiguous": ("ambiguous_priors.py", ["--simulation_time", "1.2", "--objects", "drawer,cabinet_bottom"]),
    "imperfect": ("imperfect_priors.py", ["--simulation_time", "1.5", "--no_control"]),
    "unknown": ("unknown_priors.py", ["--simulation_time", "1.5"]),
    "obsolescent": ("obsolescent_priors.py", ["--simulation_time", "2.0", "--push_time", "1.0",
                                              "--objects", "cabinet_left", "--methods", "tacman",
                                              "--controls"]),
    "grasp": ("imperfect_grasp.py", ["--simulation_time", "1.5", "--objects", "drawer",
                                     "--variants", "offset,dir30"]),
}
"""Each script's short run: (script, arguments); the module's fixtures run it with the default
``--workers 1``, :func:`test_workers_2_gives_the_same_records` again with ``--workers 2``."""

WALL_FIELDS = ("wall_time_s", "rtf")
"""The record fields that depend on the machine's speed, not on the simulation."""


def _records(out: Path) -> dict:
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    return {r["case"]: {k: v for k, v in r.items() if k not in WALL_FIELDS} for r in rows}


@pytest.fixture(scope="module")
def ambiguous(tmp_path_factory):
    out = tmp_path_factory.mktemp("ambiguous")
    _run(*RUNS["ambiguous"][:1], out, *RUNS["ambiguous"][1])
    return out


def test_ambiguous_priors(ambiguous):
    res = _outputs(ambiguous, "ambiguous_priors", 2)
    # The same start: the measured gripper pose at the first sample coincides for both objects
    # (identical fronts, handle at the front centre: (x_front − standoff, 0, z_center)).
    starts = []
    for r in res["cases"]:
        with np.load(ambiguous / "logs" / f"{r['case']}.npz") as log:
            starts.append(log["X_WG_measured"][0])
    assert np.allclose(starts[0][:3, 3], [0.75 - 0.04, 0.0, 0.35], atol=1e-3)
    assert np.allclose(starts[0], starts[1], atol=1e-4)
    # The drawer moves straight back with the preliminary direction from t ≈ 0.6 s.
    assert _by_case(res)["drawer"]["progress"] > 0.002


@pytest.fixture(scope="module")
def imperfect(tmp_path_factory):
    out = tmp_path_factory.mktemp("imperfect")
    _run(*RUNS["imperfect"][:1], out, *RUNS["imperfect"][1])
    return out


def test_imperfect_priors(imperfect):
    res = _outputs(imperfect, "imperfect_priors", 4)
    P = np.load(imperfect / "paths.npz")
    w, standoff = 0.40, 0.04
    r_mw = math.hypot(w / 2 + (w / 2 - 0.07), standoff)  # hinge at +w/2, bar at −(w/2 − 0.07)
    r_off = math.hypot(0.10, standoff)  # hinge 0.10 m in from the edge, bar at the centre
    r_conv = math.hypot(w / 2, standoff)  # a conventional door, hinged at the edge
    expected = {"microwave": (r_mw, 1.1), "off_axis_door": (r_off, r_conv / r_off)}
    for obj, (r, scale) in expected.items():
        e = res["extra"][obj]
        assert e["r_true_m"] == pytest.approx(r, abs=1e-6)
        assert e["radius_scale"] == pytest.approx(scale, abs=1e-5)
        # Same axis, same start point: the prior's point at angle s is 2·|Δr|·sin(s/2) off.
        s, true, prior = P[f"{obj}_s"], P[f"{obj}_true"], P[f"{obj}_prior"]
        gap = np.linalg.norm(prior - true, axis=1)
        np.testing.assert_allclose(gap, 2 * (scale - 1) * r * np.sin(s / 2), atol=1e-6)
        k = int(np.argmin(abs(s - math.radians(60))))
        assert gap[k] == pytest.approx((scale - 1) * r * 2 * math.sin(s[k] / 2), abs=1e-6)
        assert np.all(np.linalg.norm(true - true[0], axis=1)[1:] > 0)
    cases = _by_case(res)
    assert cases["microwave_preplanned"]["prior_radius_scale"] == pytest.approx(1.1)
    assert all(len(r["final_contact_markers"]) == 2 for r in res["cases"])


@pytest.fixture(scope="module")
def unknown(tmp_path_factory):
    out = tmp_path_factory.mktemp("unknown")
    _run(*RUNS["unknown"][:1], out, *RUNS["unknown"][1])
    return out


def test_unknown_priors(unknown):
    res = _outputs(unknown, "unknown_priors", 2)
    P = np.load(unknown / "paths.npz")
    for r in res["cases"]:
        # The grasp holds: the gripper's measured grasp point stays on the handle (its centre
        # from the logged joint position through the model) within a few mm.
        assert r["gripper_handle_gap_end_mm"] < 3.0, r
    # Neither path is a line: the ice machine's lid tilts 6 rad/m as it slides (over 0.15 m
    # the bar, 0.10 m below the tilt axis, bends well away from the chord); the vise's bar
    # turns on a 0.10 m circle while it advances.
    for obj in ("ice_machine", "vise"):
        p = P[f"{obj}_true"]
        chord = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
        off = np.linalg.norm(np.cross(p - p[0], chord), axis=1)
        assert off.max() > 0.01, obj
    v = P["vise_true"]
    np.testing.assert_allclose(np.hypot(v[:, 1] - v[0, 1], v[:, 2] - (v[0, 2] - 0.10)), 0.10, atol=1e-6)


@pytest.fixture(scope="module")
def obsolescent(tmp_path_factory):
    out = tmp_path_factory.mktemp("obsolescent")
    _run(*RUNS["obsolescent"][:1], out, *RUNS["obsolescent"][1])
    return out


def test_obsolescent_priors(obsolescent):
    res = _outputs(obsolescent, "obsolescent_priors", 2)
    cases = _by_case(res)
    pushed, control = cases["cabinet_left_tacman"], cases["cabinet_left_tacman_no_push"]
    # 60 N for 0.5 s against μ·m·g = 0.3·20·9.81 = 58.9 N of friction (plus the grasp): the
    # carcass really moves, and a push at the back corner yaws it.
    assert pushed["base_disp_before_push_mm"] < 0.05
    assert pushed["base_disp_end_mm"] > 2.0
    assert abs(pushed["base_yaw_end_deg"]) > 2.0
    # Without the push the task's own forces (< 25 N through the grasp) never slide it.
    assert control["base_disp_max_mm"] < 0.2 and abs(control["base_yaw_end_deg"]) < 0.05
    P = np.load(obsolescent / "paths.npz")
    xy = P["cabinet_left_tacman_base_xyyaw"]
    t = P["cabinet_left_tacman_t"]
    moving = np.flatnonzero(np.hypot(xy[:, 0], xy[:, 1]) > 1e-4)
    assert moving.size and t[moving[0]] >= 1.0  # nothing moves before the push starts


@pytest.fixture(scope="module")
def grasp(tmp_path_factory):
    out = tmp_path_factory.mktemp("grasp")
    _run(*RUNS["grasp"][:1], out, *RUNS["grasp"][1])
    return out


def test_imperfect_grasp(grasp):
    res = _outputs(grasp, "imperfect_grasp", 2)
    cases = _by_case(res)
    # The offset grasp starts 8 mm along the bar and 5 mm deeper than the handle centre (in G).
    np.testing.assert_allclose(cases["drawer_offset"]["initial_grasp_offset_mm"], [0, 8, 5], atol=0.5)
    # The misaligned run executes along r rotated 30° about the pinch axis; the drawer's path is
    # straight back, so the first execution leaves it 30° off.
    d = cases["drawer_dir30"]
    assert d["true_path_vs_straight_back_deg"] < 0.5
    assert d["first_execution_vs_r_deg"] < 2.0
    assert d["first_execution_vs_true_path_deg"] == pytest.approx(30.0, abs=2.0)


def test_imperfect_grasp_with_the_servo(tmp_path):
    # --method servo runs the same experiment with the continuous servo; the drawer's first
    # variant opens its first 30 mm by 1.6 s (0.6 s grasp + 0.12 m/s).
    _run("imperfect_grasp.py", tmp_path, "--simulation_time", "1.6", "--objects", "drawer",
         "--variants", "offset", "--method", "servo")
    res = _outputs(tmp_path, "imperfect_grasp", 1)
    (r,) = res["cases"]
    assert r["method"] == "servo" and r["progress"] > 0.03, r
    proc = _run("imperfect_grasp.py", tmp_path, "--method", "servoo", expect=2)
    assert "servoo" in proc.stderr


def test_bad_arguments_exit_2(tmp_path):
    proc = _run("ambiguous_priors.py", tmp_path, "--objects", "fridge", expect=2)
    assert "fridge" in proc.stderr
    proc = _run("obsolescent_priors.py", tmp_path, "--push_duration", "0.05", expect=2)
    assert "push_duration" in proc.stderr


# ------------------------------------------------------------------------------------------
# The sliding base mount (no simulation of the station).

def test_sliding_mount_sdf_and_rest():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from tacman_drake.objects import ObjectKinematics, ObjectParams, make_object_sdf

    p = ObjectParams(kind="cabinet_left", base_mount="sliding")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=0.003, discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback"), builder)
    (m,) = Parser(plant).AddModelsFromString(make_object_sdf(p), "sdf")
    plant.Finalize()
    assert {plant.get_joint(j).name(): plant.get_joint(j).type_name() for j in plant.GetJointIndices(m)
            if plant.get_joint(j).num_positions() > 0} == {
        "base_z": "prismatic", "base_planar": "planar", "door_joint": "revolute"}
    assert plant.num_positions(m) == 5 and plant.GetPositionNames(m)[-1].startswith("door_joint")
    assert plant.GetBodyByName("carcass", m).default_mass() == pytest.approx(20.0)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(1.0)
    q = plant.GetPositions(plant.GetMyContextFromRoot(sim.get_context()), m)
    # Resting on its feet in the nominal pose (the support is raised by the static sag).
    np.testing.assert_allclose(q[:4], 0.0, atol=2e-6)
    # The kinematic model is unchanged by the mount (its positions are 0 at rest).
    welded = ObjectKinematics(ObjectParams(kind="cabinet_left"))
    sliding = ObjectKinematics(p)
    for s in (0.0, 0.5, 1.0):
        np.testing.assert_allclose(sliding.X_WH(s).GetAsMatrix4(), welded.X_WH(s).GetAsMatrix4(), atol=1e-12)


def test_base_push_params():
    from tacman_drake.objects import ObjectParams
    from tacman_drake.objects.params import BasePushParams

    bp = BasePushParams(force=[0, 60, 0], point=[0.42, -0.2, 0], start_time=8.0, duration=0.5,
                        ramp_time=0.05)
    assert [bp.magnitude_scale(t) for t in (7.99, 8.0, 8.025, 8.05, 8.25, 8.475, 8.5)] == \
        pytest.approx([0, 0, 0.5, 1, 1, 0.5, 0])
    with pytest.raises(ValueError, match="base_mount: sliding"):
        ObjectParams(kind="drawer", base_push=bp)
    with pytest.raises(ValueError, match="base_mount"):
        ObjectParams(kind="drawer", base_mount="floating")
    with pytest.raises(ValueError, match="ramp_time"):
        BasePushParams(force=[0, 1, 0], duration=0.05, ramp_time=0.05).validate()
    with pytest.raises(ValueError, match="base_push.force"):
        BasePushParams(force=[0, 1]).validate()


def test_plot_experiment_redraws_and_rejects(ambiguous, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")  # no PYTHONPATH: the scripts import the installed package only
    out = tmp_path / "redrawn.png"
    proc = subprocess.run([sys.executable, str(ROOT / "analysis" / "plot_experiment.py"), str(ambiguous),
                           "-o", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == PNG_MAGIC
    proc = subprocess.run([sys.executable, str(ROOT / "analysis" / "plot_experiment.py"), str(tmp_path)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 1 and "results.json" in proc.stderr


@pytest.mark.parametrize("name", sorted(RUNS))
def test_workers_2_gives_the_same_records(name, request, tmp_path):
    # Issue 23: with --workers 2 every case was an error record ("cannot pickle
    # MultibodyPlantConfig"). Now the spawn pool's records equal the in-process run's, field by
    # field (a deterministic simulation), wall time aside.
    serial = request.getfixturevalue(name)
    script, args = RUNS[name]
    _run(script, tmp_path, *args, "--workers", "2")
    pooled, expected = _records(tmp_path), _records(serial)
    assert sorted(pooled) == sorted(expected)
    for case, record in expected.items():
        assert pooled[case]["termination"] != "error", pooled[case]
        assert pooled[case] == record, case
