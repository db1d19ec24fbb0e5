"""The evaluation suite of the paper's §V: every scenario of a suite × every method, resumable.

::

    tacman-drake eval --suite paper --methods tacman,preplanned,impedance --workers 8 \\
        --out results/eval_paper.jsonl

A suite is a list of scenario names from :mod:`tacman_drake.library` (``paper``: 25
prismatic, 25 revolute and 25 Bézier play-boards of each order 2–5; ``smoke``: a few of each), each
name in one category (``prismatic``, ``revolute``, ``PB-2`` … ``PB-5``). Every (scenario, method)
pair is one episode, run with ``stop_on_success=True`` by :func:`run_suite_episode` — locally in a
``spawn`` process pool (default), in-process (``workers=1``) or as Ray remote tasks
(``backend="ray"``); no Drake object crosses a process boundary, the worker rebuilds the scenario
from its name.

Only the parent writes ``--out``: each finished episode is appended as one JSON line — the
``run --json`` record plus ``category``, ``suite`` and ``key`` — in one fsynced write, under an
exclusive lock (:mod:`tacman_drake.batch.runner`, shared with ``tacman-drake sweep`` and the
experiments). An interrupted run loses only the episodes in flight; rerunning skips every
episode whose key — (scenario, method, seed, simulation_time), independent of the suite — is in
the file. An episode that raised is recorded with ``termination: "error"`` and ``error``, does
not stop the run, and is retried on the next run.

:func:`summarize` reduces records to SR_W per (category, method) — the numbers of the paper's
Fig. 14 — and :func:`table_markdown` writes them as markdown, with the FlowBot3D baseline kept as
a row marked not run. ``analysis/plot_suite.py`` draws Fig. 14 and Fig. 17 from the same file.

Importing this module does not import pydrake (the analysis scripts use :func:`summarize`).
"""

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Callable, Optional

from tacman_drake.batch import runner as jobs
from tacman_drake.batch import store, tables
from tacman_drake.batch.tables import markdown_table
from tacman_drake.categories import CATEGORIES
from tacman_drake.io import check_output_path
from tacman_drake.methods import get_method, method_names

KNOWN_SUITES = ("paper", "smoke", "robust")
"""The suites: the library's ``paper`` and ``smoke`` object lists, and ``robust`` (below)."""

ZETA_MM = 0.05
"""mm: the marker noise ζ of the robustness suite's noise rows (ζ and 2ζ). The paper adds
N(0, ζ²) to its simulated markers (App. A) without stating ζ; 0.05 mm is a fifth of its
simulated contact threshold ε = 0.25 mm and at the top of a GelSight tracker's sub-pixel
marker noise."""

ROBUST_OBJECTS_PER_CATEGORY = 4
"""The robustness suite runs the first 4 objects of each ``paper`` category (24 objects)."""

ROBUST_ROWS = (
    ("direction_10deg", {"direction_deg": 10.0}),
    ("direction_20deg", {"direction_deg": 20.0}),
    ("direction_30deg", {"direction_deg": 30.0}),
    ("offset_5mm", {"grasp_offset_mm": 5.0}),
    ("offset_10mm", {"grasp_offset_mm": 10.0}),
    ("noise_1zeta", {"noise_mm": ZETA_MM}),
    ("noise_2zeta", {"noise_mm": 2 * ZETA_MM}),
    ("noise_1zeta_filtered", {"noise_mm": ZETA_MM}),
    ("noise_2zeta_filtered", {"noise_mm": 2 * ZETA_MM}),
    ("noise_1zeta_smoothed", {"noise_mm": ZETA_MM}),
    ("noise_2zeta_smoothed", {"noise_mm": 2 * ZETA_MM}),
    ("noise_1zeta_averaged", {"noise_mm": ZETA_MM}),
    ("noise_2zeta_averaged", {"noise_mm": 2 * ZETA_MM}),
    ("dropout_10pct", {"dropout": 0.1}),
    ("dropout_20pct", {"dropout": 0.2}),
    ("latency_20ms", {"latency_ms": 20.0}),
    ("latency_50ms", {"latency_ms": 50.0}),
    ("gelsight_mini", {"sensor_profile": "gelsight_mini"}),
    ("gelsight_mini_averaged", {"sensor_profile": "gelsight_mini"}),
    ("digit", {"sensor_profile": "digit"}),
    ("mu_x0.5", {"mu_scale": 0.5}),
    ("mu_x1.5", {"mu_scale": 1.5}),
    ("mass_x3", {"mass_scale": 3.0}),
    ("damping_x3", {"damping_scale": 3.0}),
    ("push_5N", {"push_n": 5.0}),
    ("push_15N", {"push_n": 15.0}),
)
"""(row, perturbation) of ``--suite robust``, each on every object for the tactile methods."""
SMOOTHED = {"preprocess.enabled": True, "preprocess.temporal_filter": False, "preprocess.shear_smoothing": 1}
"""The pre-processing of the ``_smoothed`` rows: no temporal filter, each marker's ΔS the mean of
its 3 × 3 grid neighbourhood (:func:`tacman_drake.marker_filter.smooth_shear`)."""
AVERAGED = {**SMOOTHED, "preprocess.static_average.window": 20}
"""The pre-processing of the ``_averaged`` rows: ``SMOOTHED``, and before the spatial mean each
pad's frames averaged while its contact stands still, over at most 20 frames
(:class:`tacman_drake.marker_filter.StaticAverager`)."""
ROBUST_ROW_OVERLAYS = {
    "noise_1zeta_filtered": {"preprocess.enabled": True},
    "noise_2zeta_filtered": {"preprocess.enabled": True},
    "noise_1zeta_smoothed": SMOOTHED,
    "noise_2zeta_smoothed": SMOOTHED,
    "noise_1zeta_averaged": AVERAGED,
    "noise_2zeta_averaged": AVERAGED,
    "gelsight_mini_averaged": AVERAGED,
}
"""Scenario fields a row sets besides its perturbation (laid over the episode like ``--set``): the
``_filtered`` rows are the noise rows with the pre-processing step
(:class:`tacman_drake.preprocess.TactilePreprocessor`) between the sensors and the method, its
per-marker Kalman filter on; the ``_smoothed`` rows the same step with the spatial shear mean
instead (``SMOOTHED``); the ``_averaged`` rows that and the static average (``AVERAGED``),
``gelsight_mini_averaged`` through the camera profile."""

ROBUST_BASELINE_ROWS = ("direction_10deg", "direction_20deg", "direction_30deg", "noise_1zeta",
                        "noise_2zeta", "push_5N", "push_15N")
"""The rows the baselines (``preplanned``, ``impedance``) run in ``robust``: the direction (their
model / pull direction turned like r), noise (they read no markers: a control) and push rows."""


FLOWBOT = "FlowBot3D"
FLOWBOT_NOTE = "not run: needs PartNet-Mobility and trained weights, unavailable offline"

BACKENDS = jobs.BACKENDS


class SuiteError(store.JobError):
    """Bad evaluation input (suite, method, scenario name, option); the message names it."""


# ---------------------------------------------------------------------------------------------
# Suites and categories (tacman_drake.library)


def _library():
    try:
        from tacman_drake import library
    except ImportError as e:
        raise SuiteError(f"evaluation suites need tacman_drake.library, which cannot be "
                         f"imported ({e})") from None
    return library


def known_suites() -> tuple:
    return KNOWN_SUITES


def suite_names(suite: str) -> list:
    """The scenario names of ``suite``, in the library's order (SuiteError for an unknown one)."""
    if suite not in known_suites():
        raise SuiteError(f"unknown suite {suite!r}; choose from {', '.join(known_suites())}")
    if suite == "robust":
        names, taken = [], {}
        for name in _library().suite_names("paper"):
            cat = category(name)
            taken[cat] = taken.get(cat, 0) + 1
            if taken[cat] <= ROBUST_OBJECTS_PER_CATEGORY:
                names.append(name)
        return names
    return list(_library().suite_names(suite))


def robust_rows(rows=None) -> list:
    """The (row, perturbation) pairs of ``robust``, all or those named in ``rows``."""
    known = dict(ROBUST_ROWS)
    if rows is None:
        return list(ROBUST_ROWS)
    if isinstance(rows, str):
        rows = parse_list(rows, "--rows")
    for r in rows:
        if r not in known:
            raise SuiteError(f"--rows: unknown row {r!r}; choose from {', '.join(known)}")
    return [(r, v) for r, v in ROBUST_ROWS if r in rows]


def category(name: str) -> str:
    """The category of scenario ``name``: one of CATEGORIES, or ``"other"``."""
    return str(_library().category(name))


def record_category(record: dict) -> str:
    """A record's category: its ``category`` unless that is missing or ``"other"``, then the
    record's ``joint_type`` if that is prismatic or revolute (a built-in drawer or door),
    else ``"other"``."""
    cat = record.get("category")
    if cat and cat != "other":
        return str(cat)
    if record.get("joint_type") in ("prismatic", "revolute"):
        return str(record["joint_type"])
    return "other"


def method_label(method: str) -> str:
    try:
        return get_method(method).label or method
    except ValueError:  # a record of a method this process has not registered
        return method


def order_categories(cats) -> list:
    cats = set(cats)
    return [c for c in CATEGORIES if c in cats] + sorted(c for c in cats if c not in CATEGORIES)


def order_methods(methods) -> list:
    methods = set(methods)
    order = method_names()
    return [m for m in order if m in methods] + sorted(m for m in methods if m not in order)


# ---------------------------------------------------------------------------------------------
# Episodes


def episode_key(scenario: str, method: str, seed: Optional[int] = None,
                simulation_time: Optional[float] = None, perturb: Optional[dict] = None,
                overlay: Optional[dict] = None) -> str:
    """Identity of one episode — compact JSON of (scenario, method, seed, simulation_time, and
    the perturbation if any) as requested (``None``: the scenario's own value); the suite is not
    part of it."""
    key = {"scenario": scenario, "method": method, "seed": seed, "simulation_time": simulation_time}
    if perturb:
        key["perturb"] = perturb
    if overlay:
        key["overlay"] = dict(sorted(overlay.items()))
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


_LIST_EXAMPLES = {"--methods": "tacman,preplanned", "--rows": "direction_20deg,push_5N",
                  "--only": "prismatic_0,revolute_0"}


def parse_list(text: str, option: str) -> list:
    """``"a,b"`` → ``["a", "b"]``; SuiteError naming ``option`` for an empty or repeated item."""
    items = [x.strip() for x in str(text).split(",")]
    if not text or any(not x for x in items):
        example = _LIST_EXAMPLES.get(option, "a,b")
        raise SuiteError(f"{option} {text!r}: expected comma-separated names, e.g. {example}")
    for x in items:
        if items.count(x) > 1:
            raise SuiteError(f"{option} {text!r}: {x!r} given twice")
    return items


def check_methods(methods) -> list:
    """The method names, checked against the registry (:mod:`tacman_drake.methods`); default all."""
    METHODS = method_names()
    if methods is None:
        return list(METHODS)
    if isinstance(methods, str):
        methods = parse_list(methods, "--methods")
    methods = list(methods)
    if not methods:
        raise SuiteError("--methods: no method given")
    for m in methods:
        if m not in METHODS:
            raise SuiteError(f"unknown method {m!r} in --methods; choose from {', '.join(METHODS)}")
        if methods.count(m) > 1:
            raise SuiteError(f"--methods: {m!r} given twice")
    return methods


def _short_list(names, n: int = 8) -> str:
    names = list(names)
    return ", ".join(names[:n]) + (f", … ({len(names)} in all)" if len(names) > n else "")


def episodes(suite: str, methods=None, *, seed: Optional[int] = None,
             simulation_time: Optional[float] = None, limit: Optional[int] = None,
             only=None, perturb: Optional[dict] = None, rows=None, overlay: Optional[dict] = None) -> list:
    """The episode specs of ``suite`` (scenario-major: every method of one scenario together).

    ``limit``: only the first ``limit`` scenarios of each category (a balanced subset).
    ``only``: only these scenario names (each must be in the suite). ``perturb``: one
    perturbation for every episode (``--perturb``). ``overlay``: ``{path: value}`` laid over every
    episode's scenario (``--set``, :mod:`tacman_drake.overlay`; checked on the suite's first
    scenario here). ``robust``: every object × every row of
    :data:`ROBUST_ROWS` (``rows``: only these) for the tactile methods, and the baselines on
    :data:`ROBUST_BASELINE_ROWS`. Each spec holds plain data: scenario, method, seed,
    simulation_time, perturb, row, suite, category, key. SuiteError names a bad value.
    """
    suites = known_suites()
    if suite not in suites:
        raise SuiteError(f"unknown suite {suite!r}; choose from {', '.join(suites)}")
    methods = check_methods(methods)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise SuiteError(f"--seed must be an integer >= 0, got {seed!r}")
    if simulation_time is not None and not (isinstance(simulation_time, (int, float))
                                            and math.isfinite(simulation_time) and simulation_time > 0):
        raise SuiteError(f"--simulation_time must be > 0 s, got {simulation_time!r}")
    if limit is not None and only is not None:
        raise SuiteError("--limit and --only exclude each other")
    try:
        names = suite_names(suite)
    except SuiteError:
        raise
    except (KeyError, ValueError) as e:
        raise SuiteError(f"suite {suite!r}: {e}") from None
    if not names:
        raise SuiteError(f"suite {suite!r} has no scenarios")
    if only is not None:
        if isinstance(only, str):
            only = parse_list(only, "--only")
        only = list(only)
        for name in only:
            if name not in names:
                raise SuiteError(f"--only: scenario {name!r} is not in suite {suite!r} "
                                 f"(it has: {_short_list(names)})")
            if only.count(name) > 1:
                raise SuiteError(f"--only: {name!r} given twice")
        names = [n for n in names if n in only]
    cats = {name: category(name) for name in names}
    if limit is not None:
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
            raise SuiteError(f"--limit must be an integer >= 1, got {limit!r}")
        taken: dict = {}
        kept = []
        for name in names:
            taken[cats[name]] = taken.get(cats[name], 0) + 1
            if taken[cats[name]] <= limit:
                kept.append(name)
        names = kept
    if perturb:
        from tacman_drake.perturb import PerturbParams

        try:
            PerturbParams(**perturb).validate()
        except (TypeError, ValueError) as e:
            raise SuiteError(f"--perturb: {e}") from None
    if suite != "robust":
        if rows is not None:
            raise SuiteError("--rows applies to --suite robust only")
        grid = [(None, dict(perturb) if perturb else None)]
    else:
        if perturb:
            raise SuiteError("--perturb and --suite robust exclude each other (the suite has its rows)")
        grid = robust_rows(rows)

    if overlay:
        from tacman_drake import overlay as overlay_mod
        from tacman_drake.catalog import load_scenario

        overlay = {overlay_mod.canonical_path(k): v for k, v in overlay.items()}
        try:
            load_scenario(names[0], overlays=[overlay])
        except overlay_mod.OverlayError as e:
            raise SuiteError(f"--set: {e}") from None

    def runs(method, row):
        return row is None or get_method(method).tactile or row in ROBUST_BASELINE_ROWS

    row_overlays = {row: {**ROBUST_ROW_OVERLAYS.get(row, {}), **(overlay or {})} or None for row, _ in grid}
    return [{"scenario": name, "method": m, "seed": seed, "simulation_time": simulation_time,
             "perturb": pert, "row": row, "suite": suite, "category": cats[name],
             "overlay": row_overlays[row],
             "key": episode_key(name, m, seed, simulation_time, pert, row_overlays[row])}
            for name in names for row, pert in grid for m in methods if runs(m, row)]


def run_suite_episode(spec: dict) -> dict:
    """Runs one episode (in a worker or in-process) and returns its ``run --json`` record.

    ``spec`` is plain data (scenario name, method, seed, simulation_time); the scenario and the
    Drake diagram are built here: ``load_scenario(name, overlays=[overlay, perturb])`` (the
    perturbation as ``perturb.K`` fields). Always ``stop_on_success=True``.
    """
    from tacman_drake.evaluation import run_episode
    from tacman_drake.catalog import load_scenario

    perturb = {f"perturb.{k}": v for k, v in (spec.get("perturb") or {}).items()}
    scenario = load_scenario(spec["scenario"], overlays=[o for o in (spec.get("overlay"), perturb) if o])
    return run_episode(scenario, spec["method"], seed=spec["seed"],
                       simulation_time=spec["simulation_time"], stop_on_success=True)


def _describe(spec: dict) -> str:
    return (f"{spec['scenario']}/{spec['method']}" + (f" seed={spec['seed']}" if spec["seed"] is not None
                                                       else "")
            + (f" [{spec['row']}]" if spec.get("row") else "")
            + (f" perturb={spec['perturb']}" if spec.get("perturb") and not spec.get("row") else "")
            + (f" set {' '.join(f'{k}={v}' for k, v in spec['overlay'].items())}" if spec.get("overlay")
               else ""))


def _decorate(spec: dict, record: dict) -> dict:
    record = {**record, "suite": spec["suite"]}
    record["category"] = record_category({**record, "category": spec["category"]})
    if spec.get("row"):
        record["row"] = spec["row"]
    if spec.get("perturb"):
        record["perturb"] = spec["perturb"]
    if spec.get("overlay"):
        record["overlay"] = spec["overlay"]
    return record


@dataclasses.dataclass
class SuiteResult(jobs.BatchResult):
    stats: dict = dataclasses.field(default_factory=dict)  # summarize(records)
    ray_init_s: Optional[float] = None  # how long ray.init took, if this run started Ray


def default_out(suite: str) -> Path:
    return Path("results") / f"eval_{suite}.jsonl"


def run_suite(suite: str, methods=None, *, workers: Optional[int] = None, out=None, table=None,
              backend: str = "process", seed: Optional[int] = None,
              simulation_time: Optional[float] = None, limit: Optional[int] = None, only=None,
              runner: Optional[Callable[[dict], dict]] = None, progress: bool = True,
              stream=None, ray_init: Optional[dict] = None, perturb: Optional[dict] = None,
              rows=None, overlay: Optional[dict] = None) -> SuiteResult:
    """Runs every episode of ``suite`` × ``methods`` not yet in ``out``; writes the table.

    ``backend="process"``: ``workers`` > 1 a spawn process pool, 1 in-process; ``"ray"``: Ray
    remote tasks on a local instance of ``workers`` CPUs. ``runner(spec) -> record`` (default
    :func:`run_suite_episode`; a picklable top-level function for a pool or Ray). Every input is
    checked before anything runs (SuiteError). Ctrl-C re-raises KeyboardInterrupt after the
    finished episodes are on disk.
    """
    if backend not in BACKENDS:
        raise SuiteError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SuiteError(f"--workers must be an integer >= 1, got {workers!r}")
    specs = episodes(suite, methods, seed=seed, simulation_time=simulation_time, limit=limit, only=only,
                     perturb=perturb, rows=rows, overlay=overlay)
    if backend == "ray":
        jobs.import_ray()  # a clear error before the file is touched
    out = Path(out) if out is not None else default_out(suite)
    table = check_output_path(table if table is not None else out.with_suffix(".md"))  # said now, not after
    batch = jobs.run_batch(specs, runner or run_suite_episode, out, label="eval", noun="episodes",
                           workers=workers, backend=backend, decorate=_decorate,
                           head=lambda spec: f"{spec['category']} {_describe(spec)}",
                           describe=_describe, error=SuiteError, progress=progress, stream=stream,
                           ray_init=ray_init)
    rows = batch.rows
    got = [r for r in rows if r is not None]
    title = (f"Suite `{suite}`" + (f", {simulation_time:g} s cap" if simulation_time is not None else "")
             + (f", seed {seed}" if seed is not None else "") + f", from `{out.name}`")
    if suite == "robust":
        tables.write_table(table, robust_table_markdown(got, title=title))
    else:
        write_table(got, table, title=title)
    return SuiteResult(out=out, table=table, total=len(specs), skipped=batch.skipped, **batch.tally(),
                       records=rows, stats=summarize(got),
                       summary=batch.summary(f"eval {suite}", "episodes", out, table),
                       ray_init_s=batch.info.get("ray_init_s"))


# ---------------------------------------------------------------------------------------------
# SR_W per category


@dataclasses.dataclass(frozen=True)
class CategoryStats:
    """One (category, method) cell. Fractions in [0, 1]; std over objects with ddof = 0."""

    category: str
    method: str
    n: int  # episodes with a result (errors excluded)
    errors: int  # episodes whose latest record is an error
    successes: int
    mean_sr_w: Optional[float]
    std_sr_w: Optional[float]
    success_rate: Optional[float]
    mean_time_to_success_s: Optional[float]  # over successful episodes
    std_time_to_success_s: Optional[float]
    times_to_success_s: tuple  # of the successful episodes, in record order
    sr_ws: tuple = ()  # SR_W of every episode with a result, in record order

    @property
    def failures(self) -> int:
        return self.n - self.successes


def latest_records(records) -> list:
    """One record per ``key`` (the last one wins: a retried episode), first-seen order."""
    by_key: dict = {}
    for k, r in enumerate(records):
        by_key[r.get("key", ("no key", k))] = r
    return list(by_key.values())


def _mean_std(values):
    if not values:
        return None, None
    m = sum(values) / len(values)
    return m, math.sqrt(sum((v - m) ** 2 for v in values) / len(values))


def summarize(records) -> dict:
    """``{(category, method): CategoryStats}`` in category then method order.

    Records are deduplicated by ``key`` (the last wins); error records count in ``errors`` only;
    SR_W mean and std (population, ddof = 0: the spread over the category's objects) over the
    others; mean time to success over the successful ones. Category: :func:`record_category`.
    """
    groups: dict = {}
    for r in latest_records(records):
        groups.setdefault((record_category(r), str(r.get("method"))), []).append(r)
    out = {}
    for cat in order_categories(c for c, _ in groups):
        for method in order_methods(m for c, m in groups if c == cat):
            rs = groups[(cat, method)]
            ok = [r for r in rs if "error" not in r]
            sr = [float(r["sr_w"]) for r in ok if r.get("sr_w") is not None]
            wins = [r for r in ok if r.get("success")]
            times = tuple(float(r["time_to_success_s"]) for r in wins
                          if r.get("time_to_success_s") is not None)
            mean_sr, std_sr = _mean_std(sr)
            mean_t, std_t = _mean_std(list(times))
            out[(cat, method)] = CategoryStats(
                category=cat, method=method, n=len(ok), errors=len(rs) - len(ok), successes=len(wins),
                mean_sr_w=mean_sr, std_sr_w=std_sr,
                success_rate=len(wins) / len(ok) if ok else None,
                mean_time_to_success_s=mean_t, std_time_to_success_s=std_t, times_to_success_s=times,
                sr_ws=tuple(sr))
    return out


def _errors(k: int) -> str:
    return f"{k} error" + ("s" if k != 1 else "")


def _pct(mean, std) -> str:
    return "—" if mean is None else f"{100 * mean:.1f} ± {100 * std:.1f}"


def _secs(mean, std) -> str:
    return "—" if mean is None else f"{mean:.1f} ± {std:.1f}"


def table_markdown(records_or_stats, *, title: Optional[str] = None, flowbot: bool = True) -> str:
    """Markdown: SR_W (mean ± std, %) with methods as rows and categories as columns (Fig. 14),
    then per (category, method) n, successes, success rate, SR_W and time to success.

    Accepts records or the dict :func:`summarize` returns. ``flowbot``: keep the FlowBot3D row,
    marked :data:`FLOWBOT_NOTE`.
    """
    stats = records_or_stats if isinstance(records_or_stats, dict) else summarize(records_or_stats)
    cats = order_categories(c for c, _ in stats)
    methods = order_methods(m for _, m in stats)
    body = []
    for m in methods:
        cells = []
        for c in cats:
            s = stats.get((c, m))
            if s is None or s.n == 0:
                cells.append("—" if s is None else f"— ({_errors(s.errors)})")
            else:
                cells.append(f"{_pct(s.mean_sr_w, s.std_sr_w)} (n={s.n})"
                             + (f", {_errors(s.errors)}" if s.errors else ""))
        body.append([method_label(m)] + cells)
    if flowbot:
        body.append([FLOWBOT] + ([FLOWBOT_NOTE] + ["—"] * (len(cats) - 1) if cats else [FLOWBOT_NOTE]))
    header = ["method"] + (cats or [""])  # no categories: only the FlowBot3D row
    text = markdown_table(header, body, align="l" + "r" * (len(header) - 1), title=title,
                          caption="SR_W per category, mean ± std over the category's objects (%), "
                                  "n = episodes:")
    per = []
    for (c, m), s in stats.items():
        rate = "—" if s.success_rate is None else f"{100 * s.success_rate:.1f}"
        per.append([c, method_label(m), str(s.n), f"{s.successes}/{s.n}", rate,
                    _pct(s.mean_sr_w, s.std_sr_w),
                    _secs(s.mean_time_to_success_s, s.std_time_to_success_s), str(s.errors)])
    lines = [text.rstrip("\n"), "", markdown_table(
        ["category", "method", "n", "success", "success rate (%)", "SR_W (%)", "time to success (s)",
         "errors"], per, align="llrrrrrr").rstrip("\n")]
    n = sum(s.n for s in stats.values())
    e = sum(s.errors for s in stats.values())
    lines += ["", f"{n} episodes with a result" + (f", {_errors(e)} (not counted in n)" if e else "")
              + "; time to success: simulated seconds, mean ± std over the successful episodes."]
    return "\n".join(lines) + "\n"


def write_table(records, path, *, title: Optional[str] = None) -> Path:
    """Writes :func:`table_markdown` to ``path`` atomically."""
    return tables.write_table(path, table_markdown(records, title=title))


# ---------------------------------------------------------------------------------------------
# The robustness suite's table: one row per perturbation, SR_W per category and method


NOMINAL_ROW = "nominal"
"""The row of unperturbed records (e.g. the ``paper`` suite's) given beside ``robust``'s: the
reference each perturbation is read against."""


def summarize_rows(records) -> dict:
    """``{row: {(category, method): CategoryStats}}`` for records with a ``row`` (``robust``),
    in :data:`ROBUST_ROWS` order; each as :func:`summarize`. Unperturbed records (no ``row``, no
    ``perturb``) form the :data:`NOMINAL_ROW`, first, kept only for (scenario, method) pairs that
    also have a perturbed record."""
    latest = latest_records(records)
    perturbed = {(r["scenario"], r["method"]) for r in latest if r.get("row")}
    by_row: dict = {}
    for r in latest:
        if r.get("row"):
            by_row.setdefault(r["row"], []).append(r)
        elif not r.get("perturb") and (r.get("scenario"), r.get("method")) in perturbed:
            by_row.setdefault(NOMINAL_ROW, []).append(r)
    order = ([NOMINAL_ROW] if NOMINAL_ROW in by_row else []) + \
        [row for row, _ in ROBUST_ROWS if row in by_row] + sorted(
            row for row in by_row if row not in dict(ROBUST_ROWS) and row != NOMINAL_ROW)
    return {row: summarize(by_row[row]) for row in order}


def robust_table_markdown(records, *, title: Optional[str] = None) -> str:
    """Markdown: per perturbation row and method, SR_W (mean ± std %, n) per category, then the
    row's success count and errors."""
    rows = summarize_rows(records)
    cats = order_categories({c for stats in rows.values() for c, _ in stats})
    body = []
    for row, stats in rows.items():
        for m in order_methods({m for _, m in stats}):
            cells, wins, n, errors = [], 0, 0, 0
            for c in cats:
                st = stats.get((c, m))
                if st is None:
                    cells.append("—")
                    continue
                cells.append("—" if st.n == 0 else f"{_pct(st.mean_sr_w, st.std_sr_w)} ({st.n})")
                wins, n, errors = wins + st.successes, n + st.n, errors + st.errors
            body.append([row, method_label(m)] + cells + [f"{wins}/{n}", str(errors)])
    lines = [markdown_table(["row", "method"] + cats + ["success", "errors"], body,
                            align="ll" + "r" * (len(cats) + 2), title=title,
                            caption="SR_W per category, mean ± std over the objects (%), n = episodes "
                                    "with a result; success = episodes at the target:").rstrip("\n")]
    n = sum(st.n for stats in rows.values() for st in stats.values())
    lines += ["", f"{n} episodes with a result over {len(rows)} rows."]
    return "\n".join(lines) + "\n"
