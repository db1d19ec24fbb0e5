"""Fig. 8 (§IV-C, manipulation under imperfect priors) in simulation.

The pre-planned baseline knows the right model type (a revolute door, the true hinge axis
direction, the handle's start pose) but a wrong radius; Tac-Man knows nothing but "pull straight
back". Two doors:

* ``microwave`` (built-in scenario): hinged on its left edge, vertical bar near the free edge,
  r = 0.332 m. The prior's radius is +10 % (``run.prior_radius_scale: 1.1``), as the paper's
  pre-programmed arc.
* ``off_axis_door`` (built-in scenario): the hinge is set ``hinge_inset`` = 0.10 m in from the
  left edge, so the handle at the front centre turns on r = √(0.10² + 0.04²) = 0.108 m (0.04 m
  is the handle's standoff). The prior is the conventional door's model, hinged *at* the edge:
  r_conv = √((w/2)² + standoff²) = √(0.20² + 0.04²) = 0.204 m, i.e. ``prior_radius_scale`` =
  r_conv / r_true = 1.894, derived below from the object's geometry (``hinge_line`` with the
  inset and with inset 0), not typed in. The scaled prior keeps the true axis direction and
  the handle's start point and start tangent (tacman_drake.priors.revolute_prior moves the
  hinge point along the handle-to-hinge line), so the radius is the only error, as in the
  paper's "this variation can mislead prior assumptions regarding the arc trajectory's radius".

Per door, three episodes: ``preplanned`` with the wrong radius, ``preplanned`` with the true
radius (control: the baseline itself works when its model is right), ``tacman``. For a prior of
radius r_m = r + Δr about the same axis and start point, the prior's handle point at angle s is
off the true arc's by 2·|Δr|·sin(s/2) (= |Δr| at 60°); the script stores both curves.

Writes, under --out (default results/imperfect_priors/): results.jsonl / results.json (records,
plus the radii and each episode's final markers in contact per pad), results.md, logs/CASE.npz,
paths.npz (``OBJECT_true``, ``OBJECT_prior``: the handle point, m, world, on s = 0 …
``s_end`` of the prior; ``OBJECT_s``: s, rad) and imperfect_priors.png: top view of the true
arc, the prior's arc and each method's measured gripper path, and the joint position over time.

Exit status: 0 when every episode ran (whatever the task outcome), 1 if one raised, 2 on bad
arguments.

Command (full length; microwave Tac-Man ≈ 100 s of simulated time):

    python diagrams/imperfect_priors.py --simulation_time 120
"""

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from tacman_drake.episode_log import load_log
from tacman_drake.batch.experiments import (
    COMMON_COLUMNS,
    experiment_command,
    experiment_parser,
    finish,
    run_cases,
    run_script,
)
from tacman_drake import contact
from tacman_drake.objects import ObjectKinematics, hinge_line
from tacman_drake.priors import make_prior
from tacman_drake.catalog import load_scenario

FIGURE = Path(__file__).resolve().parents[1] / "analysis" / "plot_experiment.py"
EXPERIMENT = "imperfect_priors"
OBJECTS = ("microwave", "off_axis_door")
MICROWAVE_RADIUS_SCALE = 1.1  # the paper's +10 % radius error


def hinge_radius(params) -> float:
    """Distance of the handle centre from the hinge axis, m (the true arc's radius)."""
    p_WO, a = hinge_line(params)
    a = np.asarray(a, dtype=float)
    r = ObjectKinematics(params).X_WH(0.0).translation() - np.asarray(p_WO)
    return float(np.linalg.norm(r - a * (a @ r)))


def conventional_scale(params) -> float:
    """r_conv / r_true: the radius a conventional door (hinged at the edge) would have, over the
    off-axis door's true radius."""
    return hinge_radius(dataclasses.replace(params, hinge_inset=0.0)) / hinge_radius(params)


def prior_scale(obj: str, params) -> float:
    return MICROWAVE_RADIUS_SCALE if obj == "microwave" else conventional_scale(params)


def paths_for(obj: str, params, scale: float, n: int = 121) -> dict:
    """The true handle arc and the prior's, sampled on the prior's s ∈ [0, s_end]."""
    prior = make_prior(params, radius_scale=scale)
    kin = ObjectKinematics(params)
    s = np.linspace(0.0, prior.s_end, n)
    return {f"{obj}_s": s,
            f"{obj}_true": np.array([kin.X_WH(x).translation() for x in s]),
            f"{obj}_prior": np.array([prior.X_WH(x).translation() for x in s])}


def final_contact(log_path: Path, epsilon: float = contact.SIM_EPSILON) -> list:
    """Markers touching (ΔN ≥ ε) on each pad at the end of a log."""
    log = load_log(log_path)
    return [int(np.sum(log[f"markers_{side}"][-1][:, 0] >= epsilon)) for side in ("left", "right")]


def main(argv=None) -> int:
    parser = experiment_parser(__doc__, EXPERIMENT, OBJECTS, simulation_time=120.0, per="episode")
    parser.add_argument("--no_control", action="store_true",
                        help="skip the pre-planned run with the true radius")
    args = parser.parse_args(argv)

    cases, paths, extra = [], {}, {}
    for obj in args.objects:
        base = load_scenario(obj)
        scale = prior_scale(obj, base.object)
        r = hinge_radius(base.object)
        extra[obj] = {"r_true_m": round(r, 6), "radius_scale": round(scale, 6),
                      "r_prior_m": round(scale * r, 6),
                      "prior": f"r = {scale * r:.3f} m, ×{scale:.3f}",
                      "offset_at_60deg_m": round(2 * abs(scale - 1) * r * math.sin(math.radians(30)), 6)}
        paths.update(paths_for(obj, base.object, scale))
        runs = [("preplanned", scale, f"{obj}_preplanned")]
        if not args.no_control:
            runs.append(("preplanned", 1.0, f"{obj}_preplanned_true"))
        runs.append((args.method, 1.0, f"{obj}_{args.method}"))
        for method, sc, name in runs:
            scenario = load_scenario(obj, overlays=[{"name": name, "run.prior_radius_scale": sc}])
            cases.append({"case": name, "object": obj, "method": method, "scenario": scenario,
                          "simulation_time": args.simulation_time, "stop_on_success": args.stop_on_success,
                          "info": {"prior_radius_scale": round(sc, 6) if method == "preplanned" else None,
                                   "r_true_m": round(r, 6)}})
    records = run_cases(EXPERIMENT, cases, args.out, html=args.html,
                        workers=args.workers, backend=args.backend, table_only=args.table_only)
    for rec in records:
        log = args.out / "logs" / f"{rec['case']}.npz"
        if rec.get("termination") != "error" and log.is_file():
            rec["final_contact_markers"] = final_contact(log)
    columns = COMMON_COLUMNS[:2] + [("prior radius ×", "prior_radius_scale")] + COMMON_COLUMNS[2:] + [
        ("markers in contact at the end (L, R)", "final_contact_markers")]
    command = experiment_command(EXPERIMENT, argv)
    notes = "".join(f"{o}: true radius {e['r_true_m']:.4f} m, prior {e['r_prior_m']:.4f} m "
                    f"(×{e['radius_scale']:.4f}); the prior's handle point is "
                    f"{1e3 * e['offset_at_60deg_m']:.1f} "
                    "mm off the true arc at 60°.\n" for o, e in extra.items())
    return finish(EXPERIMENT, args.out, records, command=command, simulation_time=args.simulation_time,
                  columns=columns, extra=extra, figure=None if args.table_only else FIGURE,
                  expected=len(cases), paths=paths, notes=notes)


if __name__ == "__main__":
    sys.exit(run_script(main))
