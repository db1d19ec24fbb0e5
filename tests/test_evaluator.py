"""The episode as Drake systems: the evaluator's fold (pure), the method registry, a fifth method
registered and run, and which exceptions count as the method's."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import LeafSystem
from pydrake.common.value import AbstractValue

from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import build_episode_diagram, failure_kind, run_episode
from tacman_drake.evaluator import (
    CONTACT_EPSILON,
    EvaluatorSummary,
    fold_sample,
    initial_accumulators,
    twist_angle,
)
from tacman_drake.methods import (
    BUILTIN_METHODS,
    Method,
    get_method,
    method_names,
    register_method,
    unregister_method,
)
from tacman_drake.schema import MethodError, method_callback

N = 4  # markers per pad in the fold tests


def _markers(dN, dy=0.0):
    """Four markers at x = ΔN (m) (C_0: x = 0), shifted by dy (m) along y."""
    m = np.zeros((N, 3))
    m[:, 0] = dN
    m[:, 1] = np.arange(N) * 1e-3 + dy
    return m


def _fold(acc, t, q, X_PH, markers, **kw):
    return fold_sample(acc, t, q, X_PH, markers, target=kw.get("target", 0.25),
                       t_settled=kw.get("t_settled", 0.6), n_markers=N)


def test_fold_takes_c0_first_then_accumulates_from_the_settled_grasp():
    acc = _fold(initial_accumulators(N), 0.0, np.nan, None, [_markers(0.0), _markers(0.0)])
    s = EvaluatorSummary.from_vector(acc)
    assert s.t_last == 0.0 and s.samples == 0 and not s.settled and s.initial_contact() is None
    X0 = [RigidTransform([0.01, 0.0, 0.0]), RigidTransform([0.01, 0.0, 0.0])]
    # before the grasp settled: progress is read, nothing else accumulates
    acc = _fold(acc, 0.5, 0.01, X0, [_markers(2e-3, 1e-3), _markers(2e-3)])
    s = EvaluatorSummary.from_vector(acc)
    assert s.samples == 1 and s.progress == 0.01 and s.max_dN == 0.0 and s.max_slip == 0.0
    # settled at 0.6 s: ΔN 1 mm on the left pad (4 markers past ε), 0.1 mm on the right (none)
    acc = _fold(acc, 0.6, 0.02, X0, [_markers(1e-3), _markers(0.1e-3)])
    s = EvaluatorSummary.from_vector(acc)
    assert s.settled and s.initial_contact() == {"n_markers_left": N, "n_markers_right": 0, "dN_max_mm": 1.0}
    assert 0.1e-3 < CONTACT_EPSILON < 1e-3
    # the handle slides 3 mm across the left pad (y, z) and 5 mm along its normal (not slip), and
    # twists 2° about it; the left markers shear 0.4 mm
    X1 = [RigidTransform(RollPitchYaw(np.radians(2.0), 0, 0), [0.015, 3e-3, 0.0]), X0[1]]
    acc = _fold(acc, 0.65, 0.3, X1, [_markers(1.2e-3, 0.4e-3), _markers(0.1e-3)])
    s = EvaluatorSummary.from_vector(acc)
    assert s.max_slip == pytest.approx(3e-3, abs=1e-12)
    assert s.max_twist == pytest.approx(np.radians(2.0), abs=1e-12)
    assert s.max_dN == pytest.approx(1.2e-3) and s.max_dS == pytest.approx(0.4e-3)
    assert s.t_above == 0.65  # 0.3 ≥ target 0.25 since this sample
    acc = _fold(acc, 0.7, 0.4, X0, [_markers(1e-3), _markers(0.1e-3)])
    s = EvaluatorSummary.from_vector(acc)
    assert s.t_above == 0.65 and s.max_slip == pytest.approx(3e-3)  # maxima are kept
    acc = _fold(acc, 0.75, 0.2, X0, [_markers(1e-3), _markers(0.1e-3)])
    assert EvaluatorSummary.from_vector(acc).t_above is None  # fell back below the target


def test_fold_ignores_missing_markers_and_does_not_modify_its_input():
    acc = _fold(initial_accumulators(N), 0.0, np.nan, None, [_markers(0.0), _markers(0.0)])
    acc = _fold(acc, 0.6, 0.0, [RigidTransform()] * 2, [_markers(1e-3), _markers(1e-3)])
    before = acc.copy()
    lost = _markers(5e-3)
    lost[0] = np.nan  # a tracker lost one marker
    out = _fold(acc, 0.65, 0.0, [RigidTransform()] * 2, [lost, _markers(1e-3)])
    assert np.array_equal(acc, before, equal_nan=True)
    assert EvaluatorSummary.from_vector(out).max_dN == pytest.approx(5e-3)


def test_twist_angle_is_the_rotation_about_the_pad_normal_only():
    assert twist_angle(RollPitchYaw(0.1, 0, 0).ToRotationMatrix()) == pytest.approx(0.1)
    assert twist_angle(RollPitchYaw(0, 0.1, 0).ToRotationMatrix()) == pytest.approx(0.0, abs=1e-12)


def test_summary_rejects_a_short_vector():
    with pytest.raises(ValueError, match="entries"):
        EvaluatorSummary.from_vector(np.zeros(3))


def test_registry_names_the_builtins_and_rejects_bad_entries():
    assert method_names()[:4] == BUILTIN_METHODS
    assert method_names(tactile=True) == ("tacman", "servo")
    with pytest.raises(ValueError, match="unknown method 'nope'; choose from tacman, servo"):
        get_method("nope")
    with pytest.raises(ValueError, match="already registered"):
        register_method(Method("tacman", build=lambda s, X: None))
    with pytest.raises(ValueError, match="identifier"):
        register_method(Method("no way", build=lambda s, X: None))
    with pytest.raises(ValueError, match="built-in"):
        unregister_method("servo")


class HoldStill(LeafSystem):
    """A fifth method: squeezes and holds the grasp pose (no tactile input)."""

    def __init__(self, X_WG0, force):
        super().__init__()
        self._X = RigidTransform(X_WG0)
        self._force = force
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       method_callback(lambda c, o: o.set_value(self._X)))
        self.DeclareVectorOutputPort("grasp_force", 1, method_callback(self._calc_force))

    def _calc_force(self, context, output):
        if context.get_time() > 0.5 and self._force < 0:
            raise ArithmeticError("negative squeeze")
        output.SetFromVector([abs(self._force)])


@pytest.fixture
def hold_method():
    register_method(Method("hold", build=lambda scenario, X_WG0: HoldStill(X_WG0, scenario.grasp.force),
                           summary="hold the grasp", label="hold"))
    register_method(Method("hold_broken", build=lambda scenario, X_WG0: HoldStill(X_WG0, -1.0)))
    yield
    unregister_method("hold")
    unregister_method("hold_broken")


def test_a_registered_method_runs_an_episode_judged_by_the_evaluator(hold_method):
    diagram, _, controller, _ = build_episode_diagram(load_scenario("drawer"), "hold")
    assert isinstance(controller, HoldStill) and diagram.HasSubsystemNamed("evaluator")
    record = run_episode(load_scenario("drawer"), "hold", simulation_time=1.0)
    assert record["method"] == "hold" and record["termination"] == "completed"
    assert record["sim_time_s"] == pytest.approx(1.0) and record["cycles"] is None
    assert not record["success"] and abs(record["progress"]) < 1e-3  # held: the drawer stays shut
    assert record["initial_contact"]["n_markers_left"] > 0  # the squeeze reached the gel
    assert record["max_slip_mm"] < 0.5


def test_an_exception_in_a_methods_callback_is_a_controller_error(hold_method):
    record = run_episode(load_scenario("drawer"), "hold_broken", simulation_time=1.0)
    assert record["termination"] == "controller_error"
    assert record["error"] == "ArithmeticError: negative squeeze"  # the method's own exception
    assert record["sim_time_s"] == pytest.approx(0.5, abs=0.01)


def test_failure_kind_follows_the_chain_of_causes():
    try:
        try:
            raise MethodError("inner") from ValueError("x")
        except MethodError as e:
            raise RuntimeError("wrapped by the simulator") from e
    except RuntimeError as e:
        assert failure_kind(e) == "controller_error"
    assert failure_kind(RuntimeError("SAP did not converge")) == "simulator_error"


def _smoke_records(name):
    """{(scenario, method): record} of a committed smoke-suite file in docs/results/."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / "results" / name
    return {(r["scenario"], r["method"]): r for r in map(json.loads, open(path))}


def _assert_equal_but(before: dict, after: dict, ignored: set):
    """Each record of ``after`` equals its key's in ``before`` in every field not in ``ignored``."""
    for key in before:
        a = {f: v for f, v in before[key].items() if f not in ignored}
        b = {f: v for f, v in after[key].items() if f not in ignored}
        assert a == b, key


def test_the_committed_smoke_records_around_the_evaluator_system_agree_in_every_outcome():
    """A check of committed records (it runs nothing; today's code is pinned by the episode reruns of
    test_closed_loop and the rest). The committed smoke records before (593701d: the hand-written
    polling loop) and after (b62a609: EpisodeEvaluator and the simulator monitor), all four methods:
    every outcome is the same; only the sampled maxima move (docs/architecture.md says why)."""
    before, after = _smoke_records("eval_smoke_593701d.jsonl"), _smoke_records("eval_smoke_b62a609.jsonl")
    assert set(before) == set(after) and len(before) == 24
    assert {r["git_commit"][:7] for r in before.values()} == {"593701d"}
    assert {r["git_commit"][:7] for r in after.values()} == {"b62a609"}
    for key in before:
        for field in ("success", "termination", "sim_time_s", "time_to_success_s", "cycles", "sr_w",
                      "command_finite", "ik_holds"):
            assert before[key][field] == after[key][field], (key, field)
        if "articulation" in before[key]:  # read at the end: the loop sometimes one servo tick later
            a, b = before[key]["articulation"], after[key]["articulation"]
            assert a["kind"] == b["kind"] and abs(a["n"] - b["n"]) <= 1, key


def test_the_committed_smoke_records_around_the_front_door_refactor_are_equal():
    """A check of committed records (it runs nothing). Issue 20's clean-up (the shared value checks, the
    handle link written once, the studies' dataclasses, the port blocks from one list): the smoke
    suite's records at b36a41c equal those at b62a609 in every field but the commit, wall time and
    real-time factor."""
    before, after = _smoke_records("eval_smoke_b62a609.jsonl"), _smoke_records("eval_smoke_b36a41c.jsonl")
    assert set(before) == set(after) and len(before) == 24
    assert {r["git_commit"][:7] for r in after.values()} == {"b36a41c"}
    _assert_equal_but(before, after, {"git_commit", "wall_time_s", "rtf"})


def test_the_committed_smoke_records_around_the_overhead_cut_are_equal():
    """A check of committed records (it runs nothing). Issue 19's overhead cut (the methods' ticks, the arm
    commander and the GelSight readout made cheaper, bit for bit): the smoke suite's records at
    9127dc8 equal those at b36a41c in every field but the commit, wall time and real-time factor,
    for all four methods — and the scenario hash: the gel gained fields between the two (issue 21's
    ``marker_field``, ``layer_grid``, ``poissons_ratio``), whose defaults change no record."""
    before, after = _smoke_records("eval_smoke_b36a41c.jsonl"), _smoke_records("eval_smoke_9127dc8.jsonl")
    assert set(before) == set(after) and len(before) == 24
    assert {r["git_commit"][:7] for r in after.values()} == {"9127dc8"}
    assert all(before[k]["scenario_hash"] != after[k]["scenario_hash"] for k in before)  # see above
    _assert_equal_but(before, after, {"git_commit", "wall_time_s", "rtf", "scenario_hash"})
