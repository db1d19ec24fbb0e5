"""The §IV experiment scripts (``diagrams/*_priors.py``, ``diagrams/imperfect_grasp.py``) as
users of the batch runner.

Every experiment writes one results folder::

    DIR/results.jsonl    the store: one record per finished episode (run_episode's record plus
                         ``experiment``, ``case``, ``object``, ``method``, the case's own fields
                         and ``key``), appended as each episode ends; a rerun of the same command
                         skips the cases already there (an interrupted run loses nothing)
    DIR/results.json     {"experiment", "command", "simulation_time", "cases": [records], "extra"}
    DIR/results.md       the experiment's markdown table
    DIR/logs/CASE.npz    the episode logs (tacman_drake.evaluation.EpisodeLog)
    DIR/paths.npz        reference curves the figure needs (true / prior handle paths, base poses)
    DIR/EXPERIMENT.png   the figure, drawn by ``analysis/plot_experiment.py`` from these files

A case's key is its name, method, resolved-scenario hash, simulated time, stop-on-success and
replay flag, so a rerun with other settings runs again instead of reusing a stale record.
"""

import argparse
import json
import math
import os
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Callable, Optional

from tacman_drake.batch import runner as jobs
from tacman_drake.batch import store
from tacman_drake.batch.tables import records_table
from tacman_drake.io import atomic_output, write_text_atomic
from tacman_drake.methods import DEFAULT_METHOD, method_names


class ExperimentError(store.JobError):
    """Bad experiment input (a case, a folder another run holds); the message names it."""


# ---------------------------------------------------------------------------------------------
# Arguments


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def case_list(known):
    """argparse type factory: a comma-separated subset of ``known`` (order kept as given)."""

    def parse(text: str) -> list:
        names = [x.strip() for x in text.split(",") if x.strip()]
        bad = [n for n in names if n not in known]
        if not names or bad:
            raise argparse.ArgumentTypeError(
                f"unknown case(s) {', '.join(bad) or repr(text)}; choose from {', '.join(known)}")
        return names

    return parse


def experiment_parser(doc: str, experiment: str, objects, *, simulation_time: float,
                      per: str = "episode", stop_help: str = "end an episode at success",
                      tactile_method: bool = True):
    """The arguments every experiment script shares: ``--simulation_time`` (cap per ``per``, s),
    ``--out`` (default results/EXPERIMENT), ``--html``, ``--objects`` (a subset of ``objects``),
    ``--stop_on_success``, ``--workers``, ``--backend`` and, with ``tactile_method``, ``--method``
    (the tactile method the script runs: tacman or servo). The script adds its own before ``parse_args``."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--simulation_time", type=positive_float, default=simulation_time,
                        help=f"cap on simulated time per {per}, s (default {simulation_time:g})")
    parser.add_argument("--out", type=Path, default=Path("results") / experiment,
                        help=f"output folder (default results/{experiment})")
    parser.add_argument("--html", action="store_true",
                        help=f"also save a Meshcat replay per {per} (OUT/html/CASE.html)")
    parser.add_argument("--objects", type=case_list(objects), default=list(objects),
                        help=f"comma-separated subset of {','.join(objects)} "
                             f"(default {'both' if len(objects) == 2 else 'all'})")
    parser.add_argument("--stop_on_success", action="store_true", help=stop_help)
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="episodes run at once: a spawn process pool, or Ray's CPUs with "
                             "--backend ray (default 1: in-process, with a progress line per episode)")
    parser.add_argument("--backend", choices=jobs.BACKENDS, default="process",
                        help="process (default: in-process, or a spawn pool for --workers > 1) or ray "
                             "(Ray remote tasks on a local instance on the loopback; "
                             f"{jobs.RAY_HINT})")
    parser.add_argument("--table_only", action="store_true",
                        help="simulate nothing: rewrite results.md and results.json from "
                             "OUT/results.jsonl (every case must have its record; the figure is not "
                             "redrawn, plot_experiment.py does that from the folder)")
    if tactile_method:
        parser.add_argument("--method", choices=method_names(tactile=True), default=DEFAULT_METHOD,
                            help="the tactile method the experiment runs: tacman (the paper's, "
                                 "default) or servo (the continuous tactile servo)")
    return parser


def experiment_command(experiment: str, argv) -> str:
    """The command line that reproduces a run, as results.md and results.json quote it
    (``--table_only`` left out: the records it tabulates came from the command without it)."""
    args = [a for a in (sys.argv[1:] if argv is None else argv) if a != "--table_only"]
    return f"python diagrams/{experiment}.py " + " ".join(shlex.quote(a) for a in args)


def run_script(main, argv=None) -> int:
    """An experiment script's entry point: ``main(argv)``'s exit status, or 2 with the message on
    stderr when the input is bad (:class:`ExperimentError`: a folder another run holds, a
    ``--table_only`` folder without every case's record)."""
    try:
        return main(argv)
    except ExperimentError as e:
        print(f"{Path(sys.argv[0]).stem}: {e}", file=sys.stderr)
        return 2


# ---------------------------------------------------------------------------------------------
# Running the cases


def case_key(case: dict, *, html: bool) -> str:
    """Identity of a case's episode: compact JSON of name, method, resolved-scenario hash,
    simulated time, stop-on-success and the replay flag."""
    from tacman_drake.scenario import scenario_hash

    return json.dumps({"case": case["case"], "method": case["method"],
                       "scenario": scenario_hash(case["scenario"]),
                       "simulation_time": case["simulation_time"],
                       "stop_on_success": bool(case.get("stop_on_success", False)), "html": bool(html)},
                      sort_keys=True, separators=(",", ":"))


def run_case(spec: dict) -> dict:
    """The default runner: :func:`tacman_drake.evaluation.run_episode` on the case's scenario,
    its log to ``spec["log_path"]`` and, if set, a replay to ``spec["html_path"]``."""
    from tacman_drake.evaluation import run_episode, stderr_progress

    progress = stderr_progress(spec["case"]) if spec["progress"] else None
    try:
        return run_episode(spec["config"], spec["method"], simulation_time=spec["simulation_time"],
                           stop_on_success=spec["stop_on_success"], log_path=spec["log_path"],
                           html_path=spec["html_path"], progress=progress)
    finally:
        if progress is not None:
            progress.close()


def run_cases(experiment: str, cases: list, folder, *, html: bool = False, workers: int = 1,
              backend: str = "process", runner: Optional[Callable[[dict], dict]] = None,
              progress: bool = True, stream=None, table_only: bool = False) -> list:
    """Runs the cases not yet in FOLDER/results.jsonl and returns every case's latest record, in
    case order (:func:`tacman_drake.batch.runner.run_batch`).

    A case is a dict: ``case`` (name), ``object``, ``method``, ``scenario`` (a Scenario),
    ``simulation_time``, ``stop_on_success`` and optional ``info`` (JSON fields copied into the
    record). ``runner(spec) -> record`` (default :func:`run_case`) gets the case's fields with the
    scenario as ``config``, ``log_path`` (FOLDER/logs/CASE.npz), ``html_path`` and ``progress``;
    it must be a picklable top-level function for ``workers`` > 1 or ``backend="ray"`` (the
    specs, resolved Scenarios included, are pickled to the workers). An episode that raises becomes
    an error record (``termination: "error"``, retried on the next run); the others still run.
    With ``table_only`` nothing runs: each case's latest record (by case name and method, whatever
    scenario hash made it: the records are tabulated as the commit that ran them left them) is
    read from FOLDER/results.jsonl, with the fields the script derived from the episode logs
    taken from FOLDER/results.json when the logs are gone, and :class:`ExperimentError` names the
    cases that have none.
    """
    folder = Path(folder)
    names = [c["case"] for c in cases]
    if len(set(names)) != len(names):
        raise ExperimentError(f"{experiment}: case names repeat: {names}")
    specs = []
    for c in cases:
        specs.append({
            "key": case_key(c, html=html), "case": c["case"], "object": c["object"],
            "method": c["method"], "scenario": c["scenario"].name, "seed": None, "config": c["scenario"],
            "simulation_time": c["simulation_time"], "stop_on_success": bool(c.get("stop_on_success", False)),
            "info": dict(c.get("info", {})), "log_path": str(folder / "logs" / f"{c['case']}.npz"),
            "html_path": str(folder / "html" / f"{c['case']}.html") if html else None,
            "progress": progress and workers == 1 and backend == "process"})

    def decorate(spec, record):
        head = {"experiment": experiment, "case": spec["case"], "object": spec["object"],
                "method": spec["method"], **spec["info"]}
        return {**head, **record}

    if table_only:
        path = folder / "results.jsonl"
        latest = {}
        if path.is_file():
            for record in store.read_jsonl(path, who=f"tacman-drake {experiment}"):
                latest[(record.get("case"), record.get("method"))] = record
        missing = [s["case"] for s in specs if (s["case"], s["method"]) not in latest]
        if missing:
            raise ExperimentError(f"{experiment} --table_only: {path} has no record of case(s) "
                                  f"{', '.join(missing)} (run without --table_only)")
        derived = {}  # fields the script computed from the episode logs, kept in results.json
        if (folder / "results.json").is_file():
            for case in json.loads((folder / "results.json").read_text()).get("cases", []):
                derived[(case.get("case"), case.get("method"))] = case
        return [{**derived.get(key, {}), **latest[key]} for key in ((s["case"], s["method"]) for s in specs)]
    batch = jobs.run_batch(specs, runner or run_case, folder / "results.jsonl", label=experiment,
                           noun="episodes", workers=workers, backend=backend, decorate=decorate,
                           head=lambda s: f"{s['case']} ({s['method']})",
                           describe=lambda s: f"case {s['case']}", error=ExperimentError,
                           progress=progress, stream=stream)
    return [r for r in batch.rows if r is not None]


# ---------------------------------------------------------------------------------------------
# Results


def progress_display(record) -> Optional[str]:
    """The record's final joint position in display units (° or mm)."""
    q = record.get("progress")
    if q is None:
        return None
    return f"{math.degrees(q):.1f}°" if record.get("unit") == "rad" else f"{1e3 * q:.1f} mm"


COMMON_COLUMNS = [
    ("case", "case"), ("method", "method"),
    ("progress", progress_display),
    ("success", lambda r: None if r.get("success") is None else ("yes" if r["success"] else "no")),
    ("SR_W", "sr_w"), ("cycles", "cycles"),
    ("time to success (s)", "time_to_success_s"), ("sim time (s)", "sim_time_s"),
    ("termination", "termination"), ("max slip (mm)", "max_slip_mm"),
]
"""The columns of every experiment's table, ``[(header, key or callable(record))]``."""


def finish(experiment: str, folder, records: list, *, command: str, simulation_time: float,
           columns: list, extra: Optional[dict] = None, paths: Optional[dict] = None,
           notes: str = "", figure=None, expected: Optional[int] = None) -> int:
    """Writes results.json, results.md and paths.npz, prints the table and, with ``figure`` (the
    path of a plotting script taking the folder), draws the figure in a subprocess. Returns the
    exit status: 1 if an episode raised or is missing (``expected`` cases), or the figure failed."""
    import numpy as np

    folder = Path(folder)
    if paths:
        with atomic_output(folder / "paths.npz") as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **{k: np.asarray(v, dtype=float) for k, v in paths.items()})
    records = [{k: v for k, v in r.items() if k != "key"} for r in records]
    store.write_json(folder / "results.json", {"experiment": experiment, "command": command,
                                               "simulation_time": simulation_time, "cases": records,
                                               "extra": extra or {}})
    table = records_table(records, columns)
    write_text_atomic(folder / "results.md", f"# {experiment}\n\n`{command}`\n\n{table}\n{notes}")
    print(table, end="")
    status = 0
    if figure is not None:
        env = dict(os.environ)
        env.setdefault("MPLBACKEND", "Agg")
        proc = subprocess.run([sys.executable, str(figure), str(folder)], env=env, check=False)
        status = 1 if proc.returncode else 0
        if proc.returncode:
            sys.stderr.write(f"figure failed: {figure} exited with {proc.returncode} "
                             "(the records are saved)\n")
    errors = [r["case"] for r in records if r.get("termination") == "error"]
    if errors:
        sys.stderr.write(f"episodes that raised: {', '.join(errors)}\n")
        status = 1
    if expected is not None and len(records) < expected:
        sys.stderr.write(f"{expected - len(records)} of {expected} episodes have no record "
                         "(rerun to resume)\n")
        status = 1
    return status
