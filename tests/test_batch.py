"""The batch engine's pieces on their own: the store, the table writer, the experiment runner
(with a fake runner: resumable, keyed, errors retried) and sweep overlays (yaml_load_typed)."""

import json
import math

import numpy as np
import pytest

from tacman_drake.batch import experiments, store, sweep, tables
from tacman_drake.catalog import load_scenario


# --- store -------------------------------------------------------------------------------------

def test_store_writes_numpy_values_and_reads_them_back(tmp_path):
    path = tmp_path / "r.jsonl"
    store.write_jsonl(path, [{"key": "a", "x": np.float64(1.5), "v": np.arange(3)}, {"key": "b"}])
    assert [r["key"] for r in store.read_jsonl(path)] == ["a", "b"]
    assert store.read_jsonl(path)[0] == {"key": "a", "x": 1.5, "v": [0, 1, 2]}
    with open(path, "ab") as fh:
        store.append_line(fh, {"key": "c", "n": np.int64(7)})
    assert store.read_jsonl(path)[-1] == {"key": "c", "n": 7}
    with pytest.raises(TypeError, match="not JSON serialisable"):
        store.dumps({"key": "d", "bad": object()})
    assert not list(tmp_path.glob(".*.tmp"))


def test_store_writes_strict_json_non_finite_as_null(tmp_path):
    """Every line the store writes parses under RFC 8259 (no NaN / Infinity tokens)."""
    path = tmp_path / "r.jsonl"
    record = {"key": "a", "x": float("nan"), "v": np.array([1.0, np.inf]), "y": np.float32("-inf")}
    store.write_jsonl(path, [record])
    with open(path, "ab") as fh:
        store.append_line(fh, {"key": "b", "x": math.nan})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    strict = [json.loads(line, parse_constant=lambda c: pytest.fail(f"non-strict token {c}"))
              for line in text.splitlines()]
    assert strict == [{"key": "a", "x": None, "v": [1.0, None], "y": None}, {"key": "b", "x": None}]
    store.write_json(tmp_path / "r.json", {"m": math.inf})
    assert json.loads((tmp_path / "r.json").read_text()) == {"m": None}


# --- tables ------------------------------------------------------------------------------------

def test_markdown_table_cells_alignment_and_errors():
    md = tables.markdown_table(["a", "b|c", "n"], [["x|y", None, float("nan")], ["z", 2, 3.5]],
                               align="llr", title="T", caption="cap")
    lines = md.splitlines()
    assert lines[:4] == ["### T", "", "cap", ""]
    assert lines[4] == "| a | b\\|c | n |" and lines[5] == "|---|---|---:|"
    assert lines[6] == "| x|y | — | — |"  # strings pass as given; None and NaN are missing
    assert lines[7] == "| z | 2 | 3.5 |"
    with pytest.raises(ValueError, match="2 cells for 3 columns"):
        tables.markdown_table(["a", "b", "c"], [[1, 2]])
    with pytest.raises(ValueError, match="align"):
        tables.markdown_table(["a"], [[1]], align="lr")
    md = tables.records_table([{"k": 1, "v": None}],
                              [("K", "k"), ("twice", lambda r: 2 * r["k"]), ("V", "v")])
    assert md.splitlines()[-1] == "| 1 | 2 | — |"


# --- experiments: the batch runner on a results folder ------------------------------------------

CALLS = []


def fake_case(spec):
    """Stands in for run_episode: succeeds unless the case is named 'boom' (raises)."""
    CALLS.append(spec["case"])
    if spec["case"] == "boom" and not spec["config"].name.endswith("fixed"):
        raise RuntimeError("the plant blew up")
    return {"scenario": spec["config"].name, "method": spec["method"], "success": True,
            "termination": "success", "sr_w": 1.0, "progress": 0.25, "unit": "m",
            "sim_time_s": spec["simulation_time"]}


def _cases(names, t=1.0):
    base = load_scenario("drawer")
    return [{"case": n, "object": "drawer", "method": "tacman", "scenario": base if n != "boom" else
             __import__("dataclasses").replace(base, name="boom"), "simulation_time": t,
             "stop_on_success": False, "info": {"variant": n.upper()}} for n in names]


def test_experiment_cases_resume_and_errors_are_retried(tmp_path, capsys):
    CALLS.clear()
    out = tmp_path / "exp"
    recs = experiments.run_cases("ambiguous_priors", _cases(["a", "boom", "b"]), out, runner=fake_case,
                                 progress=False)
    assert CALLS == ["a", "boom", "b"]
    assert [r["case"] for r in recs] == ["a", "boom", "b"]
    assert recs[0]["experiment"] == "ambiguous_priors" and recs[0]["variant"] == "A"
    assert recs[1]["termination"] == "error" and "the plant blew up" in recs[1]["error"]
    lines = store.read_jsonl(out / "results.jsonl")
    assert len(lines) == 3 and all("key" in r for r in lines)
    # the same command again: only the error is retried
    CALLS.clear()
    recs = experiments.run_cases("ambiguous_priors", _cases(["a", "boom", "b"]), out, runner=fake_case,
                                 progress=False)
    assert CALLS == ["boom"] and len(store.read_jsonl(out / "results.jsonl")) == 4
    # another simulated time is another episode: nothing stale is reused
    CALLS.clear()
    experiments.run_cases("ambiguous_priors", _cases(["a"], t=2.0), out, runner=fake_case, progress=False)
    assert CALLS == ["a"]
    with pytest.raises(experiments.ExperimentError, match="repeat"):
        experiments.run_cases("x", _cases(["a", "a"]), out, runner=fake_case, progress=False)
    # finish: results.json / .md from the records, exit status 1 for the error and for a missing case
    status = experiments.finish("ambiguous_priors", out, recs, command="python diagrams/x.py",
                                simulation_time=1.0, columns=experiments.COMMON_COLUMNS, expected=4)
    assert status == 1
    res = json.loads((out / "results.json").read_text())
    assert [r["case"] for r in res["cases"]] == ["a", "boom", "b"] and "key" not in res["cases"][0]
    md = (out / "results.md").read_text()
    assert "| a | tacman | 250.0 mm | yes | 1.0 |" in md
    err = capsys.readouterr().err
    assert "episodes that raised: boom" in err and "1 of 4 episodes have no record" in err


def test_experiment_finish_is_zero_when_every_case_ran(tmp_path):
    recs = experiments.run_cases("ambiguous_priors", _cases(["a", "b"]), tmp_path, runner=fake_case,
                                 progress=False)
    assert experiments.finish("ambiguous_priors", tmp_path, recs, command="c", simulation_time=1.0,
                              columns=experiments.COMMON_COLUMNS, expected=2) == 0


# --- sweep overlays ------------------------------------------------------------------------------

def test_sweep_cells_are_yaml_overlays_on_the_base():
    base = load_scenario("cabinet_left")
    s = sweep.cell_scenario(base, {"gripper.gel.mu": 0.6, "grasp.force": 12})
    assert s.gripper.gel.mu == 0.6 and s.grasp.force == 12.0 and isinstance(s.grasp.force, float)
    # every other field is the base's, the base itself untouched
    assert s.object == base.object and s.controller == base.controller
    assert base.gripper.gel.mu == 0.8 and base.grasp.force == 16.0
    assert s.gripper.gel.hydroelastic_modulus == base.gripper.gel.hydroelastic_modulus
    assert sweep.overlay({"gel.mu": 0.6, "grasp.force": 12.0}) == {"gripper": {"gel": {"mu": 0.6}},
                                                                   "grasp": {"force": 12.0}}
    # values are typed as a scenario file types them: 12 is 12.0 for a float field, keys stable
    path, values = sweep.parse_set("grasp.force=12,1.6e1")
    assert values == [12.0, 16.0] and all(isinstance(v, float) for v in values)
    assert sweep.parse_set("plant_config.time_step=0.002")[1] == [0.002]
    assert sweep.parse_set("controller.direction_G=[0, 0, -1]")[1] == [[0.0, 0.0, -1.0]]
    assert math.isinf(sweep.parse_set("grasp.force=.inf")[1][0])
    with pytest.raises(sweep.SweepError, match="grasp.force must be"):
        sweep.cell_scenario(base, {"grasp.force": -1.0})


# --- eval --set: one overlay on every episode ------------------------------------------------------

def test_eval_overlay_keys_specs_and_the_episode_scenario(monkeypatch):
    from tacman_drake import evaluation
    from tacman_drake.batch import suite

    plain = suite.episodes("smoke", ["servo"], only="prismatic_0")
    laid = suite.episodes("smoke", ["servo"], only="prismatic_0", overlay={"gel.mu": 0.6})
    assert plain[0]["key"] != laid[0]["key"] and "overlay" not in json.loads(plain[0]["key"])
    assert laid[0]["overlay"] == {"gripper.gel.mu": 0.6}  # the shorthand expanded
    with pytest.raises(suite.SuiteError, match="unknown field 'gripper.gel.muu'"):
        suite.episodes("smoke", ["servo"], only="prismatic_0", overlay={"gel.muu": 0.6})
    with pytest.raises(suite.SuiteError, match="gripper.gel.mu must be"):
        suite.episodes("smoke", ["servo"], only="prismatic_0", overlay={"gel.mu": -1.0})
    seen = {}
    monkeypatch.setattr(evaluation, "run_episode", lambda s, m, **kw: seen.setdefault("s", s) and {"ok": 1})
    suite.run_suite_episode({k: v for k, v in laid[0].items() if k != "key"})
    assert seen["s"].gripper.gel.mu == 0.6 and seen["s"].name == "prismatic_0"
    assert suite._decorate(laid[0], {"scenario": "prismatic_0", "category": "prismatic"})["overlay"] == \
        {"gripper.gel.mu": 0.6}


def test_eval_set_on_the_command_line_is_checked():
    from tacman_drake.cli import main

    assert main(["eval", "--suite", "smoke", "--set", "gel.mu=0.5,0.6", "--only", "prismatic_0"]) == 2
    assert main(["eval", "--suite", "smoke", "--set", "gel.muu=0.5", "--only", "prismatic_0"]) == 2
