"""Bad input at the command line is one clear line and exit 2, never a traceback (found by a QA pass
over every subcommand): numbers out of their range are refused by the parser; a directory, a
non-UTF-8 file or a field named twice in a scenario file names the file; a port in use, a
Graphviz failure and an LCM peer that never speaks are an error line, not a traceback. Nothing
here simulates: every case fails before the first step.
"""

import re
import socket
from pathlib import Path

import pytest

from tacman_drake import cli
from tacman_drake.batch import store
from tacman_drake.catalog import load_scenario
from tacman_drake.cli import main
from tacman_drake.lcm_hub import LcmHub
from tacman_drake.perturb import PERTURB_FIELDS, parse_perturb
from tacman_drake.scenario import ScenarioError


def _fails(argv, capsys, rc=2) -> str:
    """The one error line ``main(argv)`` prints (argparse's exit 2 included)."""
    try:
        got = main(argv)
    except SystemExit as e:  # argparse: usage + one error line
        got = e.code
    err = capsys.readouterr().err
    assert got == rc, err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


@pytest.mark.parametrize("argv, says", [
    (["bench", "--calls", "0", "--sensor_only"], "--calls: expected an integer >= 1, got '0'"),
    (["bench", "--calls", "-5", "--sensor_only"], "--calls: expected an integer >= 1"),
    (["run", "--simulation_time", "inf"], "--simulation_time: expected a finite number > 0"),
    (["run", "--simulation_time", "0"], "--simulation_time: expected a finite number > 0"),
    (["run", "--time_step", "nan"], "--time_step: expected a finite number > 0"),
    (["run", "--seed", "-1"], "--seed: expected an integer >= 0, got '-1'"),
    (["eval", "--suite", "smoke", "--seed", "-3"], "--seed: expected an integer >= 0"),
    (["diagram", "--depth", "-1"], "--depth: expected an integer >= 0"),
    (["station", "--lcm", "memq://", "--wait", "-1"], "--wait: expected a finite number > 0"),
    (["control", "--lcm", "memq://", "--wait", "0"], "--wait: expected a finite number > 0"),
    (["lcm-hub", "--port", "1" + "0" * 400], "--port: expected a port number 0-65535"),  # (no OverflowError)
    (["station", "--lcm", "memq://", "--realtime_rate", "-1"],
     "--realtime_rate: expected a finite number >= 0"),
    (["lcm-hub", "--port", "99999"], "--port: expected a port number 0-65535"),
    (["lcm-hub", "--port", "-1"], "--port: expected a port number 0-65535"),
])
def test_numbers_out_of_range_are_refused_by_the_parser(argv, says, capsys):
    assert says in _fails(argv, capsys)


def test_a_plant_step_longer_than_differential_iks_period_is_refused_by_the_scenario(capsys):
    # (it once ran, and ended fault_calibration)
    assert "plant_config.time_step must be <= arm.diff_ik_period (0.01 s" in _fails(
        ["run", "--time_step", "0.5"], capsys)
    assert "arm.diff_ik_period must be a positive number, got 0.0" in _fails(
        ["run", "--set", "arm.diff_ik_period=0"], capsys)


def test_a_perturbation_out_of_range_names_the_flag(capsys):
    assert _fails(["run", "--perturb", "noise_mm=-1"], capsys) == (
        "tacman-drake: error: --perturb noise_mm=-1: perturb.noise_mm must be >= 0, got -1.0")
    with pytest.raises(ValueError,
                       match=r"--perturb direction_deg=95: perturb.direction_deg must be in \[0, 90\)"):
        parse_perturb("direction_deg=95")


def test_the_perturb_help_lists_every_perturbation():
    run = next(a for a in cli.build_parser()._actions if a.dest == "command").choices["run"]
    text = " ".join(next(a for a in run._actions if a.dest == "perturb").help.split())
    missing = [k for k in PERTURB_FIELDS if k not in text]
    assert not missing


def test_help_points_at_pages_that_exist():
    repo = Path(__file__).resolve().parents[1]
    texts = [cli.__doc__ or ""]
    parser = cli.build_parser()
    for sub in next(a for a in parser._actions if a.dest == "command").choices.values():
        texts += [sub.description or ""] + [a.help or "" for a in sub._actions]
    texts += [a.help or "" for a in next(a for a in parser._actions if a.dest == "command")._choices_actions]
    pages = set(re.findall(r"docs/[\w/]+\.md", " ".join(texts)))
    assert pages
    assert all((repo / p).exists() for p in pages), pages
    assert not any(re.search(r"README, \"?[A-Z]", t) for t in texts)  # no README section it lacks


def test_a_directory_as_scenario_or_output_names_it(tmp_path, capsys):
    d = tmp_path / "adir.yaml"
    d.mkdir()
    assert _fails(["run", str(d)], capsys) == f"tacman-drake: error: {d}: a directory, not a scenario file"
    assert _fails(["diagram", "--dot", str(d)], capsys) == f"tacman-drake: error: {d}: Is a directory"


@pytest.mark.parametrize("argv", [
    ["run", "drawer", "--log", "{d}"],
    ["run", "drawer", "--html", "{d}"],
    ["eval", "--suite", "smoke", "--only", "prismatic_0", "--methods", "tacman", "--out", "{tmp}/e.jsonl",
     "--table", "{d}", "--quiet"],
    ["sweep", "drawer", "--set", "grasp.force=12", "--out", "{tmp}/s.jsonl", "--table", "{d}", "--quiet"],
])
def test_an_output_path_that_is_a_directory_is_named_before_anything_runs(argv, tmp_path, capsys):
    # (once named as the writer's temporary file, and only after the whole run: a new user's report)
    d = tmp_path / "out_dir"
    d.mkdir()
    argv = [a.format(d=d, tmp=tmp_path) for a in argv]
    assert _fails(argv, capsys) == f"tacman-drake: error: {d}: Is a directory"
    assert not (tmp_path / "e.jsonl").exists() and not (tmp_path / "s.jsonl").exists()  # nothing ran


def test_an_output_path_under_a_file_names_the_file(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("")
    assert _fails(["run", "drawer", "--log", str(f / "run.npz")], capsys) == \
        f"tacman-drake: error: {f}: Not a directory"


def test_a_non_utf8_file_names_the_file(tmp_path):
    f = tmp_path / "bin.yaml"
    f.write_bytes(b"\xff\xfegrasp: {}\n")
    with pytest.raises(ScenarioError, match=rf"{re.escape(str(f))}: not UTF-8 text"):
        load_scenario(f)


def test_a_field_given_twice_is_an_error_not_the_last_value(tmp_path):
    f = tmp_path / "twice.yaml"
    f.write_text("grasp:\n  force: 12\ngrasp:\n  force: 13\n")
    with pytest.raises(ScenarioError,
                       match=r"twice.yaml: field 'grasp' given twice in one mapping \(lines 1 and 3\)"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match=r"field 'force' given twice"):
        load_scenario(data="grasp: {force: 12, force: 14}")
    assert load_scenario(data="grasp: {force: 12}\nrun: {seed: 3}").grasp.force == 12.0  # (one each: fine)
    merged = load_scenario(data="grasp:\n  <<: {force: 12.0, ramp_time: 0.3}\n  force: 14.0\n").grasp
    assert (merged.force, merged.ramp_time) == (14.0, 0.3)  # a YAML merge key's value may be overridden
    with pytest.raises(ScenarioError, match="malformed YAML"):
        load_scenario(data="grasp: {? [1, 2] : 3}")  # an unhashable key: YAML's own error


def test_a_set_that_makes_the_scenario_invalid_is_named_as_given(capsys):
    err = _fails(["run", "--set", "gel.mu=-1"], capsys)
    assert err.endswith("drawer.yaml: --set gel.mu=-1: gripper.gel.mu must be a positive number, got -1.0")
    assert "cell" not in err  # (sweep's word; run has no cells)
    err = _fails(["run", "--set", "grasp.force=-12", "--set", "gel.mu=0.5", "--seed", "3"], capsys)
    assert err.endswith("drawer.yaml: --set grasp.force=-12: grasp.force must be in (0, "
                        "gripper.max_force=40.0] N")  # the one that did it, not every overlay
    err = _fails(["run", "--set", "grasp.force"], capsys)
    assert "expected PATH=VALUE" in err


def test_a_list_flag_example_fits_the_flag(capsys):
    assert "e.g. direction_20deg,push_5N" in _fails(["eval", "--suite", "robust", "--rows", "a,,b"], capsys)
    assert "e.g. prismatic_0,revolute_0" in _fails(["eval", "--suite", "smoke", "--only", "x,,"], capsys)


def test_a_port_in_use_is_an_error_line(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(OSError, match=rf"LCM hub cannot listen on 127.0.0.1:{port}"):
            LcmHub(port)
        assert "LCM hub cannot listen on 127.0.0.1" in _fails(["lcm-hub", "--port", str(port)], capsys)
    with pytest.raises(ValueError, match=r"LCM hub port must be in \[0, 65535\], got 70000"):
        LcmHub(70000)


def test_an_lcm_peer_that_never_speaks_is_a_failure_line(capsys):
    err = _fails(["control", "--lcm", "memq://", "--wait", "0.2", "--simulation_time", "1"], capsys, rc=1)
    assert err.startswith("tacman-drake: error: ") and "within 0.2 s" in err


def test_a_complete_line_that_is_not_json_is_not_called_an_interrupted_write(tmp_path):
    f = tmp_path / "r.jsonl"
    f.write_text('{"key": "a"}\nnot json\n')
    said = []
    assert [r["key"] for r in store.read_jsonl(f, repair=True, warn=said.append)] == ["a"]
    assert said == [f"{f}:2: not a JSON record, ignored"]
    assert f.read_text() == '{"key": "a"}\nnot json\n'  # repair cuts only an interrupted write


def test_malformed_yaml_is_one_line_with_its_place_and_an_empty_file_is_an_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("grasp: {force: 12\n")  # an unclosed flow mapping: PyYAML's text is six lines
    assert _fails(["run", str(bad)], capsys) == (
        f"tacman-drake: error: {bad}: malformed YAML at line 2, column 1: expected ',' or '}}', "
        "but got '<stream end>' (while parsing a flow mapping)")
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing yet\n")  # once ran as the default drawer, silently
    assert _fails(["run", str(empty)], capsys).startswith(
        f"tacman-drake: error: {empty}: an empty scenario file")
    empty.write_text("{}\n")
    assert _fails(["run", str(empty)], capsys).startswith(
        f"tacman-drake: error: {empty}: an empty scenario file")
    assert load_scenario(data="# no fields\n").name == "drawer"  # text laid over the defaults: nothing to lay
