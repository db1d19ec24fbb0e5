"""Command line: ``tacman-drake run|scenarios|bench|diagram|sweep|eval`` (see README, "Command line")."""

import argparse
import json
import sys


# The episode methods (tacman_drake.evaluation.METHODS; repeated here so that `--help` does not
# import Drake; tests/test_cli.py checks they agree).
METHODS = ("tacman", "servo", "preplanned", "impedance")


def _cmd_scenarios(args) -> int:
    from tacman_drake.scenario import SCENARIO_DIR, builtin_scenarios, load_scenario

    for name in builtin_scenarios():
        s = load_scenario(name)
        print(f"{name:16s} object={s.object.kind:14s} {SCENARIO_DIR / (name + '.yaml')}")
    return 0


def _load(args):
    from tacman_drake.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.time_step is not None:
        scenario.plant_config.time_step = args.time_step
    if args.seed is not None:
        scenario.run.seed = args.seed
        scenario.sensor.seed = args.seed
    scenario.validate()
    return scenario


def _cmd_run(args) -> int:
    from tacman_drake.evaluation import run_episode, stderr_progress

    scenario = _load(args)
    progress = None if args.quiet else stderr_progress(f"{scenario.name}/{args.method}")
    record = run_episode(scenario, args.method, simulation_time=args.simulation_time, progress=progress,
                         stop_on_success=args.stop_on_success, log_path=args.log, html_path=args.html)
    if args.json:
        print(json.dumps(record))
    else:
        for key, value in record.items():
            print(f"{key:20s} {value}")
    return 0 if record["success"] else 1


def _cmd_bench(args) -> int:
    """The sensor's cost per call; the episode's RTF with and without the sensors; a profile split."""
    from tacman_drake.bench import bench_episode, sensor_read_cost

    scenario = _load(args)
    results = [sensor_read_cost(scenario, args.calls)]
    if not args.sensor_only:
        results.append(bench_episode(scenario, args.method, simulation_time=args.simulation_time))
    if args.json:
        for r in results:
            print(json.dumps(r))
        return 0
    s = results[0]
    print(f"sensor read ({s['scenario']}): {s['per_call_ms']} ms per call (median of 5 blocks of "
          f"{s['calls'] // 5}; contact faces {s['contact_faces']})")
    if len(results) > 1:
        e, p = results[1], results[1]["profile"]
        print(f"episode {e['scenario']}/{e['method']} ({e['sim_time_s']} s simulated, step {e['time_step']} s, "
              f"success {e['success']}):")
        print(f"  real-time factor with sensors   {e['rtf']}")
        print(f"  real-time factor, plant only    {e['rtf_plant_only']}")
        print(f"  sensing overhead (ratio)        {e['sensing_overhead']}")
        print(f"  profile (cProfile, {p['profiled_wall_s']} s): plant step {p['plant_ms_per_step']} ms/step "
              f"({100 * p['plant_share']:.0f} %)")
        for part in ("sensor", "controller", "diff_ik"):
            print(f"    {part:10s} {p[f'{part}_ms_per_call']} ms/call × {p[f'{part}_calls']} "
                  f"({100 * p[f'{part}_share']:.0f} %)")
    return 0


def _cmd_diagram(args) -> int:
    """Renders the wired episode diagram (station + method) with Graphviz."""
    import shutil
    import subprocess
    from pathlib import Path

    from tacman_drake.evaluation import build_episode_diagram

    scenario = _load(args)
    diagram, *_ = build_episode_diagram(scenario, args.method)
    dot = diagram.GetGraphvizString(max_depth=args.depth)
    if args.dot:
        Path(args.dot).write_text(dot)
        print(args.dot)
    if args.svg:
        here = Path(sys.executable).parent / "graphviz-pure"  # installed with this package
        exe = shutil.which("dot") or shutil.which("graphviz-pure") or (str(here) if here.exists() else None)
        if exe is None:
            raise ValueError("no Graphviz 'dot' found (pip install graphviz-pure, or the graphviz package)")
        subprocess.run([exe, "-Tsvg", "-o", args.svg], input=dot.encode(), check=True)
        print(args.svg)
    if not (args.dot or args.svg):
        print(dot)
    return 0


def _cmd_sweep(args) -> int:
    """A cartesian grid of scenario overrides, resumable, in a spawn process pool; markdown table."""
    from tacman_drake.sweep import SweepError, parse_seeds, parse_set, run_sweep, table_from_jsonl

    if args.table_only:
        if args.scenario is not None or args.set:
            raise SweepError("--table-only FILE.jsonl takes no SCENARIO or --set")
        table, summary = table_from_jsonl(args.table_only, args.table)
        print(table)
        print(summary)
        return 0
    if args.scenario is None:
        raise SweepError("sweep needs a SCENARIO (or --table-only FILE.jsonl)")
    sets = [parse_set(s) for s in args.set]
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    try:
        result = run_sweep(args.scenario, sets, method=args.method, seeds=seeds, workers=args.workers,
                           out=args.out, table=args.table, simulation_time=args.simulation_time,
                           stop_on_success=args.stop_on_success, progress=not args.quiet)
    except KeyboardInterrupt:  # finished cells are on disk; the same command resumes
        return 130
    print(result.table)
    print(result.summary)
    return 0 if result.complete else 1


def _cmd_eval(args) -> int:
    """Every scenario of a suite × every method, resumable; SR_W per category (Fig. 14)."""
    from tacman_drake.suite import parse_list, run_suite, table_markdown

    methods = parse_list(args.methods, "--methods") if args.methods is not None else None
    only = parse_list(args.only, "--only") if args.only is not None else None
    try:
        result = run_suite(args.suite, methods, workers=args.workers, out=args.out, table=args.table,
                           backend=args.backend, seed=args.seed, simulation_time=args.simulation_time,
                           limit=args.limit, only=only, progress=not args.quiet)
    except KeyboardInterrupt:  # finished episodes are on disk; the same command resumes
        return 130
    print(table_markdown(result.stats), end="")
    print(result.table)
    print(result.summary)
    return 0 if result.complete else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tacman-drake", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p):
        p.add_argument("scenario", nargs="?", default="drawer",
                       help="built-in scenario name (see `tacman-drake scenarios`) or a YAML path")
        p.add_argument("--time_step", type=float, default=None, help="override plant time step, s")
        p.add_argument("--seed", type=int, default=None, help="episode and sensor-noise seed")
        p.add_argument("--simulation_time", type=float, default=None, help="cap on simulated time, s")

    p = sub.add_parser("run", help="run one episode and report the result")
    common(p)
    p.add_argument("--method", default="tacman", choices=list(METHODS),
                   help="tacman: the paper's tactile controller (default); servo: the continuous "
                        "tactile servo (same ports, no execute/recover alternation); preplanned: follow the "
                        "kinematic model, corrupted by run.prior_xi_std (prior-based baseline); "
                        "impedance: Cartesian impedance pull along the preliminary direction")
    p.add_argument("--json", action="store_true", help="print the result as one JSON line (last line)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.add_argument("--log", metavar="RUN.npz", default=None,
                   help="save the time series (commands, poses, markers, stage, constraints, progress)")
    p.add_argument("--html", metavar="REPLAY.html", default=None,
                   help="save a self-contained Meshcat replay (Meshcat on loopback only)")
    p.add_argument("--stop_on_success", action="store_true",
                   help="end the episode as soon as ground truth passes the success threshold")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("diagram", help="render the wired diagram (station + method) with Graphviz")
    common(p)
    p.add_argument("--method", default="tacman", choices=list(METHODS))
    p.add_argument("--svg", metavar="FILE.svg", default=None, help="write an SVG (Graphviz dot)")
    p.add_argument("--dot", metavar="FILE.dot", default=None, help="write the Graphviz source")
    p.add_argument("--depth", type=int, default=2, help="how many diagram levels to expand")
    p.set_defaults(func=_cmd_diagram)

    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser("bench", help="measure the sensor's cost per call, the episode's real-time factor "
                                     "with and without the sensors, and a profile split")
    common(p)
    p.add_argument("--calls", type=int, default=500, help="sensor reads to time")
    p.add_argument("--sensor_only", action="store_true", help="skip the episode run")
    p.add_argument("--method", default="tacman", choices=list(METHODS),
                   help="method of the timed episode (run until success)")
    p.add_argument("--json", action="store_true",
                   help="one JSON line per measurement (sensor_read, episode) instead of the text table")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("sweep", help="run a grid of scenario overrides (resumable) and tabulate it")
    p.add_argument("scenario", nargs="?", default=None,
                   help="built-in scenario name or a YAML path (omit with --table-only)")
    p.add_argument("--set", action="append", default=[], metavar="PATH=v1,v2,...",
                   help="sweep a dotted Scenario field over these values (gel.X = gripper.gel.X; "
                        "null/none for an Optional field; lists as [a,b,c]); repeat for a grid")
    p.add_argument("--seeds", default=None, metavar="0,1,...", help="extra grid axis: episode seeds")
    p.add_argument("--method", default="tacman", choices=list(METHODS))
    p.add_argument("--workers", type=int, default=None,
                   help="parallel worker processes (default: os.cpu_count(); 1 = in-process)")
    p.add_argument("--out", metavar="SWEEP.jsonl", default=None,
                   help="results, one line per cell; cells already in it are skipped "
                        "(default: results/sweep_<scenario>.jsonl)")
    p.add_argument("--table", metavar="SWEEP.md", default=None,
                   help="markdown table (default: the --out path with .md)")
    p.add_argument("--table-only", metavar="SWEEP.jsonl", default=None,
                   help="only write the table of an existing sweep file")
    p.add_argument("--simulation_time", type=float, default=None, help="cap on simulated time, s")
    p.add_argument("--stop_on_success", action="store_true",
                   help="end each episode as soon as ground truth passes the success threshold")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("eval", help="run an evaluation suite (scenarios × methods, resumable); "
                                    "SR_W per category")
    p.add_argument("--suite", required=True, metavar="paper|smoke",
                   help="paper: 25 objects of each category (prismatic, revolute, PB-2..PB-5); "
                        "smoke: a few of each")
    p.add_argument("--methods", default=None, metavar="M1,M2,...",
                   help="comma-separated methods (default: all, i.e. tacman,preplanned,impedance)")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel workers (default: os.cpu_count(); 1 = in-process with --backend process)")
    p.add_argument("--backend", default="process", metavar="process|ray",
                   help="process: a local spawn process pool (default); ray: Ray remote tasks on a "
                        "local Ray instance with --workers CPUs (pip install tacman-drake[ray])")
    p.add_argument("--out", metavar="EVAL.jsonl", default=None,
                   help="results, one line per episode; episodes already in it are skipped "
                        "(default: results/eval_<suite>.jsonl)")
    p.add_argument("--table", metavar="EVAL.md", default=None,
                   help="markdown SR_W table (default: the --out path with .md)")
    p.add_argument("--seed", type=int, default=None, help="episode and sensor-noise seed of every episode "
                                                          "(default: each scenario's own)")
    p.add_argument("--simulation_time", type=float, default=None,
                   help="cap on simulated time per episode, s (default: each scenario's own)")
    subset = p.add_mutually_exclusive_group()
    subset.add_argument("--limit", type=int, default=None, metavar="K",
                        help="only the first K scenarios of each category")
    subset.add_argument("--only", default=None, metavar="NAME,...", help="only these scenarios of the suite")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_eval)

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as e:  # bad scenario/parameters/paths: one clear line
        print(f"tacman-drake: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
