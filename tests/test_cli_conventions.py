"""One command line (issue 22): the conventions every ``tacman-drake`` subcommand keeps, checked on
the parser itself (``tacman_drake.cli.build_parser``), plus strict JSON in the machine-readable lines.

- long options are spelled with underscores; a hyphenated spelling is only a deprecated alias of
  an underscore option (same ``dest``) and still parses;
- every subcommand that builds a scenario takes ``--set PATH=VALUE``;
- every subcommand on the shared batch runner takes ``--backend`` and ``--ray_address``;
- no help text lists methods other than the registry (:func:`tacman_drake.methods.method_names`)
  (or the option's own choices); an optional positional SCENARIO is shown optional in the usage line;
- the JSON lines (the CLI's ``--json`` records, diagrams/partial_slip.py's summary) are strict
  JSON: no ``NaN`` / ``Infinity`` tokens.
"""

import argparse
import inspect
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from tacman_drake import cli
from tacman_drake.batch.runner import BACKENDS
from tacman_drake.methods import method_names

from scripts import load_script

METHODS = method_names()

ROOT = Path(__file__).resolve().parents[1]


def _subparsers(parser=None) -> dict:
    parser = parser or cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _long_options(action) -> list:
    return [s for s in action.option_strings if s.startswith("--")]


def _options(p) -> set:
    return {s for a in p._actions for s in a.option_strings}


def _source(p) -> str:
    return inspect.getsource(p.get_default("func"))


def test_the_parser_walk_sees_every_subcommand():
    names = set(_subparsers())
    assert {"run", "diagram", "scenarios", "bench", "sweep", "eval", "station", "control",
            "lcm-hub"} <= names
    assert all(callable(p.get_default("func")) for p in _subparsers().values())


def test_long_options_use_underscores_and_hyphens_are_only_aliases():
    checked = 0
    for name, p in _subparsers().items():
        for action in p._actions:
            longs = _long_options(action)
            if not longs or longs == ["--help"]:
                continue
            primary, *aliases = longs
            checked += 1
            assert "-" not in primary[2:], f"{name} {primary}: the primary spelling has a hyphen"
            assert action.dest == primary[2:], f"{name} {primary}: dest {action.dest!r}"
            for alias in aliases:  # a deprecated spelling of the same option, nothing else
                assert alias[2:].replace("-", "_") == primary[2:], f"{name} {alias} is not {primary}"
    assert checked > 50


@pytest.mark.parametrize("argv, dest, value", [
    (["scenarios", "--check-reach", "smoke"], "check_reach", "smoke"),
    (["scenarios", "--check_reach", "smoke"], "check_reach", "smoke"),
    (["sweep", "--table-only", "s.jsonl"], "table_only", "s.jsonl"),
    (["sweep", "--table_only", "s.jsonl"], "table_only", "s.jsonl"),
])
def test_old_hyphenated_spellings_still_parse_to_the_same_dest(argv, dest, value):
    args = cli.build_parser().parse_args(argv)
    assert getattr(args, dest) == value
    assert not hasattr(args, dest.replace("_", "-"))


def test_every_subcommand_that_builds_a_scenario_takes_set():
    builds = re.compile(r"\b(_load|load_scenario|run_suite|run_sweep|cell_scenario)\(")
    builders = {name for name, p in _subparsers().items() if builds.search(_source(p))}
    assert builders >= {"run", "diagram", "bench", "sweep", "eval", "station", "control", "scenarios"}
    for name in builders:
        assert "--set" in _options(_subparsers()[name]), f"{name} builds a scenario but has no --set"


def test_every_subcommand_on_the_shared_runner_takes_backend():
    uses = re.compile(r"\b(run_suite|run_sweep|run_batch)\(")
    users = {name for name, p in _subparsers().items() if uses.search(_source(p))}
    assert users >= {"eval", "sweep"}
    for name in users:
        p = _subparsers()[name]
        assert {"--backend", "--ray_address", "--workers"} <= _options(p), name
        backend = next(a for a in p._actions if "--backend" in a.option_strings)
        assert backend.default == "process" and backend.metavar == "|".join(BACKENDS), name


_METHOD = "|".join(sorted(METHODS, key=len, reverse=True))
_RUN = re.compile(rf"\b(?:{_METHOD})(?:\s*[,|]\s*(?:{_METHOD})\b)+")


def _method_list_errors(text: str, expected) -> list:
    """Each list of method names in ``text`` (``a,b,c`` or ``a|b``) that is not ``expected``."""
    return [m.group(0) for m in _RUN.finditer(text)
            if re.split(r"\s*[,|]\s*", m.group(0)) != list(expected)]


def test_the_method_list_check_catches_the_old_eval_help():
    """The check below can fail: the old ``eval --methods`` help left out the servo."""
    old = "comma-separated methods (default: all, i.e. tacman,preplanned,impedance)"
    assert _method_list_errors(old, METHODS) == ["tacman,preplanned,impedance"]
    assert _method_list_errors(f"default: {','.join(METHODS)}", METHODS) == []


def test_no_help_text_lists_other_methods_than_the_code_runs():
    parsers = {"": cli.build_parser(), **_subparsers()}
    checked = 0
    for name, p in parsers.items():
        texts = [(p.description or "", METHODS), (p.format_usage(), None)]
        for action in p._actions:
            expected = list(action.choices) if action.choices and set(action.choices) <= set(METHODS) \
                else METHODS
            texts.append((f"{action.help or ''} {action.metavar or ''}", expected))
            described = re.findall(rf"\b({_METHOD}):", action.help or "")
            if described:  # "tacman: …; servo: …": every choice described, once
                assert described == list(action.choices or METHODS), (name, action.dest, described)
                checked += 1
        for text, expected in texts:
            if expected is not None:
                errors = _method_list_errors(text, expected)
                assert not errors, f"{name or 'tacman-drake'}: help lists methods {errors}, not {expected}"
            checked += len(_RUN.findall(text))
    eval_methods = next(a for a in _subparsers()["eval"]._actions if a.dest == "methods")
    assert ",".join(METHODS) in eval_methods.help
    assert set(cli.METHOD_HELP) == set(METHODS)
    assert checked >= 3


def test_an_optional_scenario_is_shown_optional():
    seen = 0
    for name, p in _subparsers().items():
        for action in p._actions:
            if action.option_strings or action.dest != "scenario":
                continue
            seen += 1
            usage = " ".join(p.format_usage().split())
            assert action.nargs == "?", name
            assert f"[{action.metavar or action.dest}]" in usage, (name, usage)
            assert action.metavar == "SCENARIO", name
            if action.default is not None:
                assert f"default: {action.default}" in action.help, name
    assert seen >= 6


# ---------------------------------------------------------------------------------------------
# Strict JSON


def _strict_loads(line: str):
    def reject(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(line, parse_constant=reject)


def _nan_record():
    return {"success": False, "sr_w": math.nan, "rtf": math.inf, "slip": [1.0, -math.inf],
            "np": np.float64("nan"), "f32": np.float32("nan"), "arr": np.array([0.5, np.nan]),
            "n": np.int64(3), "ok": np.bool_(True), "nested": {"t": (math.nan, 2.0)}}


def test_plain_json_dumps_is_not_strict():
    """The control: json.dumps writes NaN, which a strict parser rejects."""
    with pytest.raises(ValueError, match="NaN"):
        _strict_loads(json.dumps({"sr_w": math.nan}))


def test_the_cli_json_line_is_strict_json():
    line = cli.json_line(_nan_record())
    assert "\n" not in line and "NaN" not in line and "Infinity" not in line
    assert _strict_loads(line) == {"success": False, "sr_w": None, "rtf": None, "slip": [1.0, None],
                                   "np": None, "f32": None, "arr": [0.5, None], "n": 3, "ok": True,
                                   "nested": {"t": [None, 2.0]}}


def test_the_cli_prints_json_records_through_the_strict_line():
    for command in (cli._cmd_run, cli._cmd_bench, cli._cmd_station, cli._cmd_control):
        src = inspect.getsource(command)
        assert "json.dumps" not in src and "json_line(" in src, command.__name__


def _partial_slip_script():
    return load_script(ROOT / "diagrams" / "partial_slip.py", "partial_slip_script")


def test_partial_slip_prints_strict_json_for_nan():
    """The twist load has no brush column (NaN) and a run may never reach gross slip (NaN)."""
    mod = _partial_slip_script()
    summary = {load: {"load": load, "limit": 1.5, "q": [0.2, 0.4], "measured": [0.9, 0.5],
                      "brush": np.full(2, np.nan).tolist() if load == "twist" else [0.8, 0.4],
                      "cattaneo_mindlin": [0.86, 0.7], "contact_cells": 12,
                      "gross_slip_q": math.nan if load == "twist" else 1.02, "wall_time": np.float64(3.5)}
               for load in ("shear", "twist")}
    line = mod.json_line(summary)
    assert "NaN" not in line and " " not in line  # compact, as before
    back = _strict_loads(line)
    assert back["twist"]["brush"] == [None, None] and back["twist"]["gross_slip_q"] is None
    assert back["shear"]["brush"] == [0.8, 0.4] and back["shear"]["gross_slip_q"] == 1.02
    assert "print(json_line(summary))" in inspect.getsource(mod.main)


# ---------------------------------------------------------------------------------------------
# --backend reaches the runner; --set reaches the scenarios' reach check


class _FakeResult:
    table, summary, complete = "| table |", "summary", True


def test_sweep_passes_backend_and_ray_address_as_eval_does(monkeypatch, tmp_path, capsys):
    from tacman_drake.batch import suite as suite_mod
    from tacman_drake.batch import sweep as sweep_mod

    calls = {}

    def fake_sweep(scenario, sets, *, method="tacman", seeds=None, workers=None, out=None, table=None,
                   simulation_time=None, stop_on_success=False, progress=True, backend="process",
                   ray_init=None):
        calls["sweep"] = {"backend": backend, "ray_init": ray_init}
        return _FakeResult()

    def fake_suite(suite, methods=None, **kw):
        calls["eval"] = {"backend": kw["backend"], "ray_init": kw["ray_init"]}
        raise KeyboardInterrupt  # stop before the table

    monkeypatch.setattr(cli, "_terminate_as_interrupt", lambda: None)  # leave pytest's SIGTERM alone
    monkeypatch.setattr(sweep_mod, "run_sweep", fake_sweep)
    monkeypatch.setattr(suite_mod, "run_suite", fake_suite)
    out = str(tmp_path / "s.jsonl")
    ray = ["--backend", "ray", "--ray_address", "10.0.0.1:6379"]
    assert cli.main(["sweep", "drawer", "--set", "grasp.force=12,16", "--out", out, *ray]) == 0
    assert cli.main(["eval", "--suite", "smoke", "--out", out, *ray]) == 130
    assert calls["sweep"] == calls["eval"] == {"backend": "ray", "ray_init": {"address": "10.0.0.1:6379"}}
    assert cli.main(["sweep", "drawer", "--set", "grasp.force=12,16", "--out", out]) == 0
    assert calls["sweep"] == {"backend": "process", "ray_init": None}


def test_sweep_bad_backend_is_a_clear_error(monkeypatch, tmp_path, capsys):
    # run_sweep itself refuses the backend before it loads the scenario or runs a cell
    monkeypatch.setattr(cli, "_terminate_as_interrupt", lambda: None)
    out = tmp_path / "s.jsonl"
    for backend, words in (("dask", "unknown backend 'dask'"),):
        argv = ["sweep", "drawer", "--set", "grasp.force=12,16", "--backend", backend, "--out", str(out)]
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("tacman-drake: error: ") and words in err, err
    assert not out.exists()


def test_run_sweep_takes_the_runner_backend():
    from tacman_drake.batch.sweep import SweepError, run_sweep

    assert {"backend", "ray_init"} <= set(inspect.signature(run_sweep).parameters)
    with pytest.raises(SweepError, match="unknown backend 'dask'"):
        run_sweep("drawer", ["grasp.force=12,16"], backend="dask", out="/nonexistent/x.jsonl")


def test_scenarios_check_reach_applies_set(monkeypatch, capsys):
    from tacman_drake import library
    from tacman_drake.batch import suite as suite_mod

    seen = []
    monkeypatch.setattr(suite_mod, "suite_names", lambda suite: ["drawer", "cabinet_left"])
    monkeypatch.setattr(library, "reachable", lambda s: seen.append(list(s.arm.base_xyz)) or True)
    assert cli.main(["scenarios", "--check-reach", "smoke", "--set", "arm.base_xyz=[-0.9,0,0]"]) == 0
    assert seen == [[-0.9, 0.0, 0.0]] * 2
    assert capsys.readouterr().out.strip().endswith("2/2 reachable")
    assert cli.main(["scenarios", "--set", "arm.base_xyz=[-0.9,0,0]"]) == 2
    assert "--check_reach" in capsys.readouterr().err


def test_the_progress_line_ends_when_an_episode_ends_early(monkeypatch, capsys):
    # `run --json --stop_on_success` once printed its record on the progress bar's line: the bar
    # ended its line only at the time cap (a new user's report).
    from tacman_drake import evaluation

    def early(scenario, method, *, progress=None, **kwargs):
        for t in (0.0, 0.5, 1.0, 2.8):  # success at 2.8 s of a 60 s cap
            progress(t, 60.0, 0.1 * t)
        return {"success": True}

    monkeypatch.setattr(evaluation, "run_episode", early)
    assert cli.main(["run", "drawer", "--json"]) == 0
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)

    p = evaluation.StderrProgress("x")
    p(60.0, 60.0, 0.3)  # at the cap the line ends by itself; close adds nothing
    p.close()
    assert capsys.readouterr().err.count("\n") == 1
