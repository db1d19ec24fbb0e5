"""Parameter sweeps: parsing and validation, the grid and its keys, resumability with a fake
runner (including a corrupt last line and an interrupted run), the markdown table, the process
pool, and one real two-cell sweep through the command line."""

import json

import pytest

from tacman_drake.cli import main
from tacman_drake.catalog import load_scenario
from tacman_drake.batch.sweep import (
    SweepError,
    apply,
    cell_key,
    cell_scenario,
    field_type,
    grid,
    parse_set,
    read_jsonl,
    run_sweep,
    table_from_jsonl,
    table_markdown,
)

# --- parsing and validation ------------------------------------------------------------------

@pytest.mark.parametrize("arg, path, values", [
    ("grasp.force=12,16", "grasp.force", [12.0, 16.0]),
    ("gripper.gel.hydroelastic_modulus=1e5,2.0e5", "gripper.gel.hydroelastic_modulus", [1e5, 2e5]),
    ("gel.hydroelastic_modulus=1e5", "gripper.gel.hydroelastic_modulus", [1e5]),  # shorthand
    ("object.handle.mu=0.5, 0.8", "object.handle.mu", [0.5, 0.8]),
    ("controller.direction_adaptation=0,0.5,1", "controller.direction_adaptation", [0.0, 0.5, 1.0]),
    ("plant_config.time_step=0.003,0.004", "plant_config.time_step", [0.003, 0.004]),
    ("controller.stall_cycles=4,8", "controller.stall_cycles", [4, 8]),
    ("plant_config.use_sampled_output_ports=true,False", "plant_config.use_sampled_output_ports",
     [True, False]),
    ("plant_config.discrete_contact_approximation=sap,lagged",
     "plant_config.discrete_contact_approximation", ["sap", "lagged"]),
    ("object.moving_mass=null,3", "object.moving_mass", [None, 3.0]),  # Optional[float]
    ("gel.torsional_stiffness=~,0.5", "gripper.gel.torsional_stiffness", [None, 0.5]),  # YAML null
    ("controller.direction_G=[0,0,-1],[0, 0.1, -1]", "controller.direction_G",
     [[0.0, 0.0, -1.0], [0.0, 0.1, -1.0]]),
])
def test_parse_set_good(arg, path, values):
    assert parse_set(arg) == (path, values)


def test_unknown_path_names_it_and_the_known_fields():
    for arg in ("gripper.gel.modulus=1", "gel.modulus=1"):
        with pytest.raises(SweepError) as e:
            parse_set(arg)
        msg = str(e.value)
        assert "unknown field 'gripper.gel.modulus'" in msg
        assert "known: width, length, thickness, hydroelastic_modulus" in msg and "mu" in msg
    with pytest.raises(SweepError, match=r"unknown field 'grasp.forc' \(known: force, ramp_time"):
        parse_set("grasp.forc=1")
    with pytest.raises(SweepError, match=r"unknown field 'gripperr' \(known: name, plant_config, arm"):
        parse_set("gripperr.gel.mu=1")
    with pytest.raises(SweepError, match="'grasp.force' is a float field, it has no field 'x'"):
        parse_set("grasp.force.x=1")


@pytest.mark.parametrize("arg, words", [
    # the values are typed by yaml_load_typed, as in a scenario file; the message names the path,
    # the value as given, the loader's reason and the field's type
    ("grasp.force=12,strong", ["grasp.force", "'strong'", "could not convert string to float",
                               "(field type: float)"]),
    ("controller.stall_cycles=1.5", ["controller.stall_cycles", "'1.5'", "Expected a <class 'int'>"]),
    ("plant_config.use_sampled_output_ports=maybe", ["use_sampled_output_ports", "'maybe'",
                                                     "Expected a <class 'bool'>"]),
    ("grasp.force=null", ["grasp.force", "NoneType"]),  # not Optional
    ("gel.torsional_stiffness=None", ["'None'", "float or null"]),  # YAML's null is null or ~
    ("grasp.force=[1", ["grasp.force", "unbalanced '['"]),
    ("grasp.force={a", ["grasp.force", "not a YAML value"]),
    ("controller.direction_G=0,0,-1", ["controller.direction_G", "list in brackets"]),
    ("grasp.force=", ["grasp.force", "no values"]),
    ("grasp.force", ["expected PATH=VALUE, or PATH=v1,v2"]),
    ("grasp.force=12,12.0", ["given twice"]),
])
def test_bad_value_names_path_and_value(arg, words):
    with pytest.raises(SweepError) as e:
        parse_set(arg)
    for w in words:
        assert w in str(e.value)


def test_non_leaf_path_is_an_error():
    for arg, where in (("gel=1", "gripper.gel"), ("object.handle=1", "object.handle"),
                       ("plant_config=1", "plant_config")):
        with pytest.raises(SweepError, match=f"'{where}' is a group of fields, not a value"):
            parse_set(arg)
    assert field_type("gel.mu") is float


def test_grid_size_order_and_keys():
    sets = [parse_set("grasp.force=12,14,16"), parse_set("gel.mu=0.6,0.8")]
    cells = grid(sets)
    assert len(cells) == 6
    assert cells[0] == {"grasp.force": 12.0, "gripper.gel.mu": 0.6}
    assert cells[1] == {"grasp.force": 12.0, "gripper.gel.mu": 0.8}  # first path varies slowest
    keys = {cell_key("drawer", c, method="tacman", seed=0) for c in cells}
    assert len(keys) == 6
    # stable: independent of assignment order and of how the value was spelled
    a = cell_key("drawer", {"grasp.force": 16.0, "gripper.gel.mu": 0.8})
    b = cell_key("drawer", {"gripper.gel.mu": 0.8, "grasp.force": float("16")})
    assert a == b and json.loads(a)["cell"] == {"grasp.force": 16.0, "gripper.gel.mu": 0.8}
    assert a != cell_key("drawer", {"grasp.force": 16.0, "gripper.gel.mu": 0.8}, seed=1)
    assert a != cell_key("drawer", {"grasp.force": 16.0, "gripper.gel.mu": 0.8}, method="preplanned")
    assert grid([]) == [{}]
    with pytest.raises(SweepError, match="swept twice"):
        grid([parse_set("gel.mu=0.5"), parse_set("gripper.gel.mu=0.6")])


def test_apply_copies_and_validate_names_the_cell():
    base = load_scenario("drawer")
    s = apply(base, "gel.mu", 0.5)
    assert s.gripper.gel.mu == 0.5 and base.gripper.gel.mu == 0.8  # a deep copy
    s = apply(base, "plant_config.time_step", 0.004)
    assert s.plant_config.time_step == 0.004 and base.plant_config.time_step == 0.003
    s = cell_scenario(base, {"object.moving_mass": None, "controller.direction_adaptation": 0.0})
    assert s.object.moving_mass is None and s.controller.direction_adaptation == 0.0
    with pytest.raises(SweepError, match=r"cell gripper.gel.mu=-1 .*gripper.gel.mu must be a positive"):
        cell_scenario(base, {"gripper.gel.mu": -1.0, "grasp.force": 12.0})
    with pytest.raises(SweepError, match=r"cell grasp.force=12 gripper.gel.mu=-1: gripper.gel.mu"):
        cell_scenario(base, {"grasp.force": 12.0, "gripper.gel.mu": -1.0})


# --- resumability with a fake runner ---------------------------------------------------------

def fake_runner(spec):
    """Stands in for run_cell: a record shaped like run_episode's, from the cell values."""
    force = spec["cell"].get("grasp.force", 16.0)
    seed = 0 if spec["seed"] is None else spec["seed"]
    return {"scenario": "drawer", "method": spec["method"], "seed": seed,
            "success": force >= 14, "sr_w": min(force / 16, 1.0), "progress": 0.01 * force, "target": 0.25,
            "sim_time_s": 1.0, "wall_time_s": 0.5, "rtf": 2.0,
            "time_to_success_s": 0.9 if force >= 14 else None, "termination": "success" if force >= 14
            else "timeout", "cycles": int(force), "max_slip_mm": 0.1, "max_dN_mm": 0.9, "max_dS_mm": 0.2,
            "initial_contact": None, "time_step": 0.003}


class Counting:
    def __init__(self, fail_on=(), interrupt_after=None):
        self.calls, self.fail_on, self.interrupt_after = [], set(fail_on), interrupt_after

    def __call__(self, spec):
        if self.interrupt_after is not None and len(self.calls) == self.interrupt_after:
            raise KeyboardInterrupt
        self.calls.append(spec["cell"]["grasp.force"])
        if spec["cell"]["grasp.force"] in self.fail_on:
            raise RuntimeError("solver blew up")
        return fake_runner(spec)


def _lines(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


def test_resume_skips_finished_cells_and_repairs_a_partial_line(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    sets = ["grasp.force=12,14,16"]
    run = Counting()
    result = run_sweep("drawer", sets, workers=1, out=out, runner=run)
    assert run.calls == [12.0, 14.0, 16.0] and result.complete and result.successes == 2
    lines = _lines(out)
    assert [x["cell"] for x in lines] == [{"grasp.force": f} for f in (12.0, 14.0, 16.0)]
    assert all("key" in x and x["termination"] for x in lines)
    assert (tmp_path / "s.md").exists()

    run = Counting()  # everything done: nothing runs
    result = run_sweep("drawer", sets, workers=1, out=out, runner=run)
    assert run.calls == [] and result.skipped == 3 and result.ran == 0

    # an interrupted write: the last line cut short, and one cell missing
    good = out.read_text().splitlines(keepends=True)
    out.write_text(good[0] + good[2] + good[1][: len(good[1]) // 2])
    capsys.readouterr()
    run = Counting()
    result = run_sweep("drawer", sets, workers=1, out=out, runner=run)
    assert "ignored a partial last line" in capsys.readouterr().err
    assert run.calls == [14.0] and result.skipped == 2 and result.complete
    text = out.read_text()
    assert text.endswith("\n") and len(text.splitlines()) == 3
    assert sorted(x["cell"]["grasp.force"] for x in _lines(out)) == [12.0, 14.0, 16.0]  # clean JSON

    # a complete last line that only lost its newline is kept, and the newline restored
    out.write_text(out.read_text().rstrip("\n"))
    run = Counting()
    run_sweep("drawer", sets, workers=1, out=out, runner=run, progress=False)
    assert run.calls == [] and out.read_text().endswith("}\n") and len(_lines(out)) == 3

    # a different setting is a different cell
    run = Counting()
    run_sweep("drawer", sets, workers=1, out=out, runner=run, simulation_time=2.0)
    assert run.calls == [12.0, 14.0, 16.0]


def test_interrupted_run_resumes_and_errors_are_retried(tmp_path):
    out = tmp_path / "s.jsonl"
    sets = ["grasp.force=12,14,16"]
    with pytest.raises(KeyboardInterrupt):
        run_sweep("drawer", sets, workers=1, out=out, runner=Counting(interrupt_after=1), progress=False)
    assert [x["cell"]["grasp.force"] for x in _lines(out)] == [12.0]

    run = Counting(fail_on={16.0})
    result = run_sweep("drawer", sets, workers=1, out=out, runner=run, progress=False)
    assert run.calls == [14.0, 16.0] and result.errors == 1 and not result.complete
    err = _lines(out)[-1]
    assert err["termination"] == "error" and "solver blew up" in err["error"]
    assert "error: RuntimeError: solver blew up" in (tmp_path / "s.md").read_text()

    run = Counting()  # the errored cell is retried; its new record wins in the table
    result = run_sweep("drawer", sets, workers=1, out=out, runner=run, progress=False)
    assert run.calls == [16.0] and result.complete and result.errors == 0
    assert "error" not in (tmp_path / "s.md").read_text()


def test_bad_cell_fails_before_anything_runs(tmp_path):
    run = Counting()
    with pytest.raises(SweepError, match=r"cell grasp.force=12 gripper.gel.mu=-1: gripper.gel.mu"):
        run_sweep("drawer", ["grasp.force=12", "gel.mu=0.8,-1"], workers=1, out=tmp_path / "s.jsonl",
                  runner=run)
    assert run.calls == [] and not (tmp_path / "s.jsonl").exists()


def test_process_pool_with_seeds(tmp_path):
    out = tmp_path / "pool.jsonl"
    result = run_sweep("drawer", ["grasp.force=12,16"], seeds=[0, 1], workers=2, out=out,
                       runner=fake_runner, progress=False)
    assert result.total == 4 and result.complete
    got = sorted((x["cell"]["grasp.force"], x["seed"]) for x in _lines(out))
    assert got == [(12.0, 0), (12.0, 1), (16.0, 0), (16.0, 1)]
    assert "| grasp.force | seed | success |" in (tmp_path / "pool.md").read_text()


# --- the table -------------------------------------------------------------------------------

def test_table_from_a_handwritten_jsonl(tmp_path, capsys):
    rows = [
        {"key": "a", "cell": {"grasp.force": 12.0, "gripper.gel.mu": 0.8}, "success": False, "sr_w": 0.0,
         "cycles": 3, "time_to_success_s": None, "wall_time_s": 1.23, "rtf": 0.98, "max_dN_mm": 0.8,
         "max_dS_mm": 0.1, "max_slip_mm": 0.05, "termination": "timeout", "seed": 0, "method": "tacman"},
        {"key": "b", "cell": {"grasp.force": 16.0, "gripper.gel.mu": 0.8}, "success": True, "sr_w": 1.0,
         "cycles": 9, "time_to_success_s": 13.25, "wall_time_s": 20.0, "rtf": 1.01, "max_dN_mm": 0.95,
         "max_dS_mm": 0.3, "max_slip_mm": 0.11, "termination": "stalled", "seed": 0, "method": "tacman"},
        {"key": "c", "cell": {"grasp.force": 20.0, "gripper.gel.mu": 0.8}, "success": False,
         "termination": "error", "error": "RuntimeError: boom | bang", "seed": 0, "method": "tacman"},
    ]
    md = table_markdown(rows)
    lines = md.splitlines()
    assert lines[0] == ("| grasp.force | gripper.gel.mu | success | SR_W | cycles | t success (s) | wall (s) "
                        "| RTF | max ΔN (mm) | max ΔS (mm) | max slip (mm) | termination |")
    assert lines[2] == "| 12 | 0.8 | no | 0.000 | 3 | — | 1.2 | 0.98 | 0.800 | 0.100 | 0.050 | timeout |"
    assert lines[3] == ("| 16 | 0.8 | yes | 1.000 | 9 | 13.25 | 20.0 | 1.01 | 0.950 | 0.300 | 0.110 "
                        "| stalled |")
    assert lines[4].startswith("| 20 | 0.8 | error | — |") and "boom \\| bang" in lines[4]
    assert "3 cells: 1 success, 1 failure, 1 error" in md

    jsonl = tmp_path / "hand.jsonl"
    retried = {k: v for k, v in rows[2].items() if k != "error"}  # a later line for key c wins
    retried.update(success=True, sr_w=1.0, cycles=5, time_to_success_s=9.0, wall_time_s=10.0, rtf=1.0,
                   max_dN_mm=1.0, max_dS_mm=0.4, max_slip_mm=0.2, termination="success")
    jsonl.write_text("".join(json.dumps(r) + "\n" for r in rows + [retried]) + '{"key": "d", "cel')
    table, summary = table_from_jsonl(jsonl)
    assert table == tmp_path / "hand.md" and "3 cells: 2 success, 1 failure" in summary
    text = table.read_text()
    assert "| 20 | 0.8 | yes | 1.000 | 5 | 9.00 |" in text and "error" not in text
    assert not list(tmp_path.glob("*.tmp"))
    assert jsonl.read_text().endswith('"cel')  # --table-only reads, never repairs

    capsys.readouterr()
    assert main(["sweep", "--table-only", str(jsonl), "--table", str(tmp_path / "t.md")]) == 0
    cap = capsys.readouterr()
    assert str(tmp_path / "t.md") in cap.out and "2 success" in cap.out
    assert "partial last line" in cap.err
    assert len(read_jsonl(jsonl, warn=lambda m: None)) == 4


# --- the command line ------------------------------------------------------------------------

def test_cli_bad_input_exits_2(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    assert main(["sweep", "drawer", "--set", "gel.modulus=1,2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown field 'gripper.gel.modulus'" in err and "hydroelastic_modulus" in err
    assert main(["sweep", "drawer", "--set", "gel.mu=0.5,-1", "--out", str(out)]) == 2
    assert "cell gripper.gel.mu=-1" in capsys.readouterr().err
    assert main(["sweep", "drawer", "--out", str(out)]) == 2
    assert main(["sweep", "drawer", "--set", "grasp.force=12", "--seeds", "0,x", "--out", str(out)]) == 2
    assert main(["sweep", "--table-only", str(tmp_path / "none.jsonl")]) == 2
    assert not out.exists()


def test_cli_real_two_cell_sweep(tmp_path, capsys):
    out, table = tmp_path / "real.jsonl", tmp_path / "real.md"
    rc = main(["sweep", "drawer", "--set", "grasp.force=12,16", "--simulation_time", "0.7",
               "--workers", "1", "--out", str(out), "--quiet"])
    assert rc == 0  # ran; neither cell opens the drawer in 0.7 s
    lines = _lines(out)
    assert [x["cell"] for x in lines] == [{"grasp.force": 12.0}, {"grasp.force": 16.0}]
    for x in lines:
        assert x["scenario"] == "drawer" and x["success"] is False and x["sim_time_s"] == pytest.approx(0.7)
        assert x["termination"] == "timeout" and x["initial_contact"]["n_markers_left"] > 0
    assert lines[0]["max_dN_mm"] < lines[1]["max_dN_mm"]  # a softer squeeze presses the gel less
    assert table.exists() and "| grasp.force |" in table.read_text()
    assert str(table) in capsys.readouterr().out

    # The same sweep in a spawn pool of two (issue 23): the same records, wall time aside.
    pooled = tmp_path / "pooled.jsonl"
    assert main(["sweep", "drawer", "--set", "grasp.force=12,16", "--simulation_time", "0.7",
                 "--workers", "2", "--out", str(pooled), "--quiet"]) == 0

    def strip(rows):
        return sorted(({k: v for k, v in x.items() if k not in ("wall_time_s", "rtf")} for x in rows),
                      key=lambda x: x["cell"]["grasp.force"])

    assert strip(_lines(pooled)) == strip(lines)
