"""Tac-Man's recoveries under marker noise (issue 18): the ideal sensor, 2ζ noise through the
shear mean, and 2ζ through the shear mean and the static average, on one object.

Runs Tac-Man three times for --time s of simulation (no stop at success) and reads its ``state``
output (:attr:`TacManController.state_codec`) after every simulator step. A recovery starts when
the stage goes to ``recover`` and ends when it goes back to ``execute``; its Kabsch iterations are
the controller's ``recovery_iterations`` then. A check after a recovery motion is the moment the
controller decides again — another iteration, or the cycle's end — and its f_d (``constraints``'
fourth entry) is reported over α·d against the resume level ``resume_fraction`` (0.5). Prints one
line per case and one line of strict JSON, writes the JSON to --out and a figure to --figure
(cycles over time; f_d at every check after a recovery motion).

Usage:
  python diagrams/recovery_under_noise.py [--scenario pb4_3] [--time 30]
      [--out docs/results/recovery_under_noise.json] [--figure docs/figures/recovery_under_noise.png]
"""

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

from tacman_drake import io
from tacman_drake.batch.suite import AVERAGED, SMOOTHED, ZETA_MM
from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode
from tacman_drake.schema import Stage

CASES = (("ideal", {}), ("2ζ, shear mean", {"perturb.noise_mm": 2 * ZETA_MM, **SMOOTHED}),
         ("2ζ, shear mean + static average", {"perturb.noise_mm": 2 * ZETA_MM, **AVERAGED}))
"""(label, scenario overlay): the robust suite's `noise_2zeta_smoothed` and `noise_2zeta_averaged`
rows' settings, and none."""


def recoveries(scenario, time: float) -> dict:
    """Runs Tac-Man on ``scenario`` for ``time`` s; its cycles over time, each recovery's Kabsch
    iterations and the f_d / (α·d) at every check after a recovery motion, and the record."""
    p = scenario.controller
    fd_bound = p.alpha * p.d
    trace = {"t": [], "cycles": []}
    its, checks = [], []
    last = {"stage": None, "iterations": 0}

    def step(t, view):
        c = view.controller
        s = c.state_codec.unpack(c.GetOutputPort("state").Eval(view.controller_context))
        stage, k = int(s.stage), int(s.recovery_iterations)
        if stage == Stage.RECOVER and last["stage"] == Stage.RECOVER and k > last["iterations"] >= 1:
            checks.append(float(s.constraints[3]) / fd_bound)  # checked after a motion: iterate again
        if stage == Stage.EXECUTE and last["stage"] == Stage.RECOVER:
            its.append(last["iterations"])
            if last["iterations"] >= 1:
                checks.append(float(s.constraints[3]) / fd_bound)  # checked: the cycle ends
        last["stage"], last["iterations"] = stage, k
        trace["t"].append(float(t))
        trace["cycles"].append(int(s.cycles))

    record = run_episode(scenario, "tacman", simulation_time=time, step_monitor=step)
    return {"record": record, "iterations": its, "checks": checks, "trace": trace,
            "max_iterations": p.max_recovery_iterations, "resume_level": p.resume_fraction}


def summary(result: dict) -> dict:
    its, checks = result["iterations"], result["checks"]
    r = result["record"]
    return {"cycles": r["cycles"], "progress": r["progress"], "recoveries": len(its),
            "one_iteration": sum(k == 1 for k in its),
            "at_max_iterations": sum(k >= result["max_iterations"] for k in its),
            "fd_checks": len(checks),
            "fd_check_min": round(min(checks), 3) if checks else None,
            "fd_check_median": round(statistics.median(checks), 3) if checks else None,
            "fd_check_max": round(max(checks), 3) if checks else None,
            "resume_level": result["resume_level"]}


def figure(results: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for k, (label, res) in enumerate(results.items()):
        a.step(res["trace"]["t"], res["trace"]["cycles"], where="post", label=label)
        y = np.asarray(res["checks"])
        b.scatter(np.full(len(y), k) + np.random.default_rng(k).uniform(-0.25, 0.25, len(y)), y, s=6)
    a.set(xlabel="simulated time (s)", ylabel="execute–recover cycles", title=title)
    a.legend()
    level = next(iter(results.values()))["resume_level"]
    b.axhline(level, color="k", ls="--", lw=1, label=f"resume level ({level} α·d)")
    b.axhline(1.0, color="r", ls=":", lw=1, label="bound α·d")
    b.set_xticks(range(len(results)), [label.replace(", ", ",\n") for label in results])
    b.set(ylabel="f_d / (α·d) at each check after a recovery motion")
    b.legend(loc="upper right")
    fig.tight_layout()
    io.save_png_atomic(fig, path, 110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="pb4_3")
    parser.add_argument("--time", type=float, default=30.0, help="simulated time per case, s")
    parser.add_argument("--out", type=Path, default=Path("docs/results/recovery_under_noise.json"))
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/recovery_under_noise.png"))
    args = parser.parse_args(argv)
    if not args.time > 0:
        print("--time must be > 0 s", file=sys.stderr)
        return 2
    results, out = {}, {"scenario": args.scenario, "time_s": args.time, "cases": {}}
    for label, overlay in CASES:
        res = recoveries(load_scenario(args.scenario, overlays=overlay), args.time)
        results[label] = res
        out["cases"][label] = s = summary(res)
        print(f"{label}: {s['cycles']} cycles, progress {s['progress']}, {s['recoveries']} recoveries "
              f"({s['one_iteration']} of one iteration, {s['at_max_iterations']} at the maximum), f_d at "
              f"{s['fd_checks']} checks {s['fd_check_min']}–{s['fd_check_max']} of α·d "
              f"(median {s['fd_check_median']})", flush=True)
    out["git_commit"] = results[CASES[0][0]]["record"]["git_commit"]
    io.write_text_atomic(args.out, io.json_line(out) + "\n")
    figure(results, args.figure, f"Tac-Man on {args.scenario}, first {args.time:g} s")
    print(io.json_line(out, compact=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
