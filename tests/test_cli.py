"""The command line: built-ins, run records, logs and replays, the diagram, and clear errors."""

import json

import numpy as np
import pytest

from tacman_drake.cli import main


def test_scenarios_lists_the_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "drawer" in out and "cabinet_left" in out
    assert "cabinet_bottom" in out and "cabinet_right" in out  # every paper object has a name
    assert "prismatic_K" in out and "pbN_SEED" in out
    assert "suite paper  150 objects" in out and "suite smoke    6 objects" in out


def test_unknown_scenario_is_a_clear_error(capsys):
    assert main(["run", "no_such_thing", "--json"]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'no_such_thing'" in err and "drawer" in err


def test_bad_yaml_names_the_field(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("gripper: {gel: {mu: slippery}}\n")
    assert main(["run", str(bad)]) == 2
    assert "gripper.gel.mu" in capsys.readouterr().err


def test_short_run_writes_log_and_replay(tmp_path, capsys):
    log, html = tmp_path / "run.npz", tmp_path / "replay.html"
    rc = main(["run", "drawer", "--json", "--quiet", "--simulation_time", "0.8",
               "--log", str(log), "--html", str(html)])
    record = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rc == 1 and record["success"] is False  # 0.8 s: grasped, not yet open
    assert record["termination"] == "timeout"
    for key in ("scenario", "method", "seed", "success", "sr_w", "progress", "target", "sim_time_s",
                "wall_time_s", "rtf", "termination", "cycles", "max_slip_mm", "initial_contact"):
        assert key in record
    data = np.load(log)
    assert data["t"][-1] == pytest.approx(0.8)
    assert data["markers_left"].shape[1:] == (49, 3)
    assert json.loads(str(data["meta"]))["scenario"] == "drawer"
    assert "meshcat" in html.read_text().lower()
    assert not list(tmp_path.glob("*.tmp"))


def test_diagram_writes_graphviz(tmp_path):
    dot, svg = tmp_path / "station.dot", tmp_path / "station.svg"
    assert main(["diagram", "drawer", "--dot", str(dot), "--svg", str(svg)]) == 0
    text = dot.read_text()
    assert "station" in text and "tacman" in text and "X_WG_command" in text
    assert svg.read_text().lstrip().startswith("<?xml")


def test_help_and_the_shared_schema_import_no_drake():
    """The CLI's `--help`, the schema (methods, stages, terminations, log keys) and the plots'
    imports stay pydrake-free: one definition, no copies kept in sync by hand."""
    import subprocess
    import sys

    code = ("import sys, tacman_drake.schema, tacman_drake.batch.suite, tacman_drake.cli as c\n"
            "try:\n    c.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print('pydrake' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False"
