"""Parameter sweeps: a cartesian grid of scenario overrides, run in a process pool, resumable.

::

    tacman-drake sweep drawer --set grasp.force=12,16 --set gel.mu=0.6,0.8 --workers 2

Each ``--set PATH=v1,v2,...`` names one field of :class:`~tacman_drake.scenario.Scenario` by its
dotted path (``gel.X`` is short for ``gripper.gel.X``) and the values it takes; the grid is the
cartesian product (times ``--seeds``, if given). A cell is a YAML overlay — ``--set gel.mu=0.6``
is ``{gripper: {gel: {mu: 0.6}}}`` — laid over the base scenario by
:func:`~tacman_drake.catalog.load_scenario` (``overlays=[cell]``: ``yaml_load_typed(schema=Scenario,
defaults=base)``), so a value is typed and checked exactly as in a scenario file. Every cell is
checked — path, value types and ``Scenario.validate()`` — before anything runs. A cell runs as its
own episode (:func:`~tacman_drake.evaluation.run_episode`) in a ``spawn`` worker process that
rebuilds the scenario from its name and the cell's assignments (no Drake object crosses a process
boundary).

The parent process alone appends each finished cell to the JSONL file as one line — the run
record plus ``cell`` ({path: value}) and ``key`` — in one write, flushed and fsynced, so an
interrupted sweep loses only the cells in flight; rerunning the same command skips every cell
whose key is already in the file. A cell whose episode raised is recorded with ``error`` and
``termination: "error"`` and is retried on the next run. The markdown table
(:func:`write_table`) is written atomically after the grid, or from a JSONL alone
(``tacman-drake sweep --table-only FILE.jsonl``).

The pure pieces — :func:`parse_set`, :func:`apply`, :func:`grid`, :func:`cell_key` — and
:func:`run_sweep` (with an injectable ``runner``) are usable and testable on their own.
"""

import itertools
import json
import os
from pathlib import Path
from typing import Callable, Optional

from tacman_drake import overlay as overlay_mod
from tacman_drake.batch import runner as jobs
from tacman_drake.batch import store, tables
from tacman_drake.batch.tables import markdown_table
from tacman_drake.catalog import load_scenario
from tacman_drake.io import check_output_path

class SweepError(store.JobError, overlay_mod.OverlayError):
    """Bad sweep input (path, value, grid cell or file); the message names what is wrong."""


def _sweep_errors(fn):
    """``fn`` of :mod:`tacman_drake.overlay` with its OverlayError as a SweepError."""
    def wrapped(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except SweepError:
            raise
        except overlay_mod.OverlayError as e:
            raise SweepError(str(e)) from None
    wrapped.__doc__, wrapped.__name__ = fn.__doc__, fn.__name__
    return wrapped


field_type = _sweep_errors(overlay_mod.field_type)
parse_value = _sweep_errors(overlay_mod.parse_value)
parse_set = _sweep_errors(overlay_mod.parse_set)


@_sweep_errors
def apply(scenario, path: str, value):
    """``scenario`` with the field at ``path`` set to ``value``: ``load_scenario(defaults=scenario,
    overlays=[(path, value)], validate=False)`` (a new scenario, not validated). SweepError for a
    bad path or value."""
    return load_scenario(defaults=scenario, overlays=[(path, value)], validate=False)


@_sweep_errors
def cell_scenario(base, cell: dict):
    """``base`` with the grid cell ``{path: value}`` laid over it, validated:
    ``load_scenario(defaults=base, overlays=[cell])``. SweepError naming the cell."""
    return load_scenario(defaults=base, overlays=[cell])


canonical_path, overlay = overlay_mod.canonical_path, overlay_mod.overlay
load_overlay = overlay_mod.load_overlay
format_value, format_cell = overlay_mod.format_value, overlay_mod.format_cell


def grid(sets) -> list:
    """Cartesian product of ``[(path, [values]), ...]`` → ``[{path: value, ...}, ...]``.

    The first path varies slowest. Repeated paths (after shorthand expansion) are an error.
    """
    sets = list(sets)
    paths = [canonical_path(p) for p, _ in sets]
    for p in paths:
        if paths.count(p) > 1:
            raise SweepError(f"field {p!r} is swept twice (one --set per field)")
    return [dict(zip(paths, combo)) for combo in itertools.product(*(list(v) for _, v in sets))]


def cell_key(scenario: str, cell: dict, *, method: str = "tacman", seed: Optional[int] = None,
             simulation_time: Optional[float] = None, stop_on_success: bool = False) -> str:
    """Stable identity of one grid cell: compact JSON of everything that decides its result."""
    return json.dumps({"scenario": scenario, "cell": dict(sorted(cell.items())), "method": method,
                       "seed": seed, "simulation_time": simulation_time,
                       "stop_on_success": bool(stop_on_success)},
                      sort_keys=True, separators=(",", ":"))


def parse_seeds(text: str) -> list:
    try:
        seeds = [int(s) for s in text.split(",")]
    except ValueError:
        raise SweepError(f"--seeds {text!r}: expected comma-separated integers, e.g. 0,1,2") from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise SweepError(f"--seeds {text!r}: seeds must be distinct and >= 0")
    return seeds


def default_out(scenario: str) -> Path:
    return Path("results") / f"sweep_{Path(scenario).stem}.jsonl"


# ---------------------------------------------------------------------------------------------
# The JSONL file


def read_jsonl(path, *, repair: bool = False, warn: Optional[Callable[[str], None]] = None) -> list:
    """The records in a sweep JSONL file, in file order (:func:`tacman_drake.batch.store.read_jsonl`).

    A last line that is not valid JSON is the trace of an interrupted write: it is ignored with a
    warning and, with ``repair``, cut off the file (a complete last line that only lacks its
    newline gets one). Other unparsable lines, or lines without a ``key``, are ignored with a
    warning.
    """
    return store.read_jsonl(path, repair=repair, warn=warn, who="tacman-drake sweep")


# ---------------------------------------------------------------------------------------------
# Running


def run_cell(spec: dict) -> dict:
    """Runs one grid cell (in a worker process or in-process) and returns its run record.

    ``spec`` holds only plain data: ``scenario`` (name or path), ``cell``, ``method``, ``seed``,
    ``simulation_time``, ``stop_on_success``; the scenario and the Drake diagram are rebuilt here.
    """
    from tacman_drake.evaluation import run_episode

    scenario = _sweep_errors(load_scenario)(spec["scenario"], overlays=[spec["cell"]])
    return run_episode(scenario, spec["method"], seed=spec["seed"],
                       simulation_time=spec["simulation_time"],
                       stop_on_success=spec["stop_on_success"])


SweepResult = jobs.BatchResult  # cells of the grid, in grid order


def run_sweep(scenario: str, sets, *, method: str = "tacman", seeds=None, workers: Optional[int] = None,
              out=None, table=None, simulation_time: Optional[float] = None,
              stop_on_success: bool = False, runner: Optional[Callable[[dict], dict]] = None,
              progress: bool = True, stream=None, backend: str = "process",
              ray_init: Optional[dict] = None) -> SweepResult:
    """Runs the grid of ``sets`` (``[(path, [values])]`` or ``["PATH=v1,v2"]``) on ``scenario``.

    Validates every cell first (SweepError on bad input, before anything runs), skips cells whose
    key is already in ``out``, runs the rest (``workers`` > 1: a spawn process pool; 1: in-process)
    with ``runner(spec) -> record`` (default :func:`run_cell`; must be a picklable top-level
    function for a pool), appends each finished cell to ``out`` and writes the table to ``table``.
    ``backend``/``ray_init``: as :func:`tacman_drake.batch.suite.run_suite` (``"ray"``: Ray remote
    tasks on a local instance, or the cluster ``ray_init`` names).
    """
    from tacman_drake.methods import get_method

    try:
        get_method(method)
    except ValueError as e:
        raise SweepError(str(e)) from None
    sets = [parse_set(s) if isinstance(s, str) else (canonical_path(s[0]), list(s[1])) for s in sets]
    for path, _ in sets:
        field_type(path)
    seeds = list(seeds) if seeds is not None else None
    if not sets and not seeds:
        raise SweepError("nothing to sweep: give at least one --set PATH=v1,v2,... (or --seeds)")
    if simulation_time is not None and not simulation_time > 0:
        raise SweepError(f"--simulation_time must be > 0, got {simulation_time}")
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise SweepError(f"--workers must be >= 1, got {workers}")
    if backend not in jobs.BACKENDS:
        raise SweepError(f"unknown backend {backend!r}; choose from {', '.join(jobs.BACKENDS)}")
    if backend == "ray":
        jobs.import_ray()  # a clear error before anything runs
    base = load_scenario(scenario)
    cells = grid(sets)
    specs = []
    source = str(Path(scenario).resolve()) if (Path(scenario).suffix in (".yaml", ".yml")
                                              or Path(scenario).exists()) else scenario
    for cell in cells:
        cell_scenario(base, cell)  # every cell checked before anything runs
        for seed in (seeds if seeds is not None else [None]):
            specs.append({"scenario": source, "cell": cell, "method": method, "seed": seed,
                          "simulation_time": simulation_time, "stop_on_success": bool(stop_on_success),
                          "key": cell_key(scenario, cell, method=method, seed=seed,
                                          simulation_time=simulation_time,
                                          stop_on_success=stop_on_success)})

    out = Path(out) if out is not None else default_out(scenario)
    table = check_output_path(table if table is not None else out.with_suffix(".md"))  # said now, not after
    batch = jobs.run_batch(specs, runner or run_cell, out, label="sweep", noun="cells", workers=workers,
                           decorate=lambda spec, record: {**record, "cell": spec["cell"]},
                           head=lambda spec: format_cell(spec["cell"], spec["seed"]),
                           describe=lambda spec: format_cell(spec["cell"], spec["seed"]),
                           error=SweepError, progress=progress, stream=stream, backend=backend,
                           ray_init=ray_init)
    rows = batch.rows
    paths = [p for p, _ in sets] + (["seed"] if seeds is not None else [])
    title = (f"Sweep of `{scenario}` ({method}"
             + (f", {simulation_time:g} s" if simulation_time is not None else "")
             + (", stop on success" if stop_on_success else "") + f"), from `{out.name}`")
    write_table([r for r in rows if r is not None], table, paths=paths, title=title)
    return SweepResult(out=out, table=table, total=len(specs), skipped=batch.skipped, **batch.tally(),
                       records=rows, summary=batch.summary(f"sweep {scenario}", "cells", out, table))


# ---------------------------------------------------------------------------------------------
# The table

COLUMNS = ("success", "SR_W", "cycles", "t success (s)", "wall (s)", "RTF", "max ΔN (mm)",
           "max ΔS (mm)", "max slip (mm)", "termination")


def table_markdown(records, *, paths=None, title: Optional[str] = None) -> str:
    """Markdown table, one row per record: swept values, then the result columns.

    ``paths``: the swept columns (default: every path in the records' ``cell``, in first-seen
    order, plus ``seed`` if the records' seeds differ). Later records with the same ``key``
    replace earlier ones (a retried cell).
    """
    by_key = {}
    for r in records:
        by_key[r.get("key", id(r))] = r
    rows = list(by_key.values())
    if paths is None:
        paths = []
        for r in rows:
            for p in r.get("cell", {}):
                if p not in paths:
                    paths.append(p)
        if len({r.get("seed") for r in rows}) > 1:
            paths.append("seed")
        if len({r.get("method") for r in rows}) > 1:
            paths.append("method")
    header = list(paths) + list(COLUMNS)
    left = set(range(len(paths))) | {len(paths), len(header) - 1}  # swept values, success, termination
    body = []
    for r in rows:
        swept = []
        for p in paths:
            if p in ("seed", "method"):
                swept.append(r.get(p))
            else:
                c = r.get("cell", {})
                swept.append(format_value(c[p]) if p in c else None)
        if "error" in r:
            results = ["error"] + [None] * (len(COLUMNS) - 2) + [f"error: {r['error']}"]
        else:
            results = [
                "yes" if r.get("success") else "no",
                tables.cell(r.get("sr_w"), "{:.3f}"),
                r.get("cycles"),
                tables.cell(r.get("time_to_success_s"), "{:.2f}"),
                tables.cell(r.get("wall_time_s"), "{:.1f}"),
                tables.cell(r.get("rtf"), "{:.2f}"),
                tables.cell(r.get("max_dN_mm"), "{:.3f}"),
                tables.cell(r.get("max_dS_mm"), "{:.3f}"),
                tables.cell(r.get("max_slip_mm"), "{:.3f}"),
                r.get("termination"),
            ]
        body.append([tables.cell(x) for x in swept + results])
    table = markdown_table(header, body, title=title,
                           align="".join("l" if k in left else "r" for k in range(len(header))))
    return table + "\n" + summarize(rows) + "\n"


def summarize(records) -> str:
    """One line: cells, successes, errors, mean SR_W, total wall time."""
    ok = [r for r in records if "error" not in r]
    n_err = len(records) - len(ok)
    sr = [r["sr_w"] for r in ok if r.get("sr_w") is not None]
    wall = sum(r.get("wall_time_s") or 0.0 for r in ok)
    return (f"{len(records)} cells: {sum(1 for r in ok if r.get('success'))} success, "
            f"{sum(1 for r in ok if not r.get('success'))} failure"
            + (f", {n_err} error" if n_err else "")
            + (f"; mean SR_W {sum(sr) / len(sr):.3f}" if sr else "") + f"; {wall:.1f} s wall in episodes")


def write_table(records, path, *, paths=None, title: Optional[str] = None) -> Path:
    """Writes :func:`table_markdown` to ``path`` atomically."""
    return tables.write_table(path, table_markdown(records, paths=paths, title=title))


def table_from_jsonl(jsonl, table=None) -> tuple:
    """Writes the table of an existing sweep JSONL (default: same stem, ``.md``); returns
    ``(table path, one-line summary)``. The file itself is not modified."""
    jsonl = Path(jsonl)
    if not jsonl.exists():
        raise SweepError(f"sweep file not found: {jsonl}")
    records = read_jsonl(jsonl)
    if not records:
        raise SweepError(f"{jsonl}: no sweep records in it")
    table = Path(table) if table is not None else jsonl.with_suffix(".md")
    by_key = {r["key"]: r for r in records}
    scenarios = sorted({str(r.get("scenario")) for r in by_key.values()})
    write_table(records, table, title=f"Sweep of {', '.join(scenarios)}, from `{jsonl.name}`")
    return table, summarize(list(by_key.values()))
