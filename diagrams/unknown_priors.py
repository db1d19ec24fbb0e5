"""Fig. 9 (§IV-D, manipulation under unknown priors) in simulation.

Two mechanisms that neither a prismatic nor a revolute model describes, opened by Tac-Man with a
rough preliminary direction and no model at all (built-in scenarios):

* ``ice_machine``: a lid that slides out towards the robot and tilts its bottom edge up at once
  (a prismatic and a revolute joint coupled by a ``drake:mimic`` constraint, 6 rad per m of
  slide); r = "straight back".
* ``vise``: a crank bar 0.10 m from a screw axis along world x, 0.10 m advance per turn, so the
  bar moves on a helix; r = the bar's initial sideways motion (+y world), ignoring the advance.

The true handle path is the object's kinematic model (``ObjectKinematics.X_WH(s)``, used here
for the figure only; Tac-Man never sees it). The handle's ground-truth path during the episode
is the same model evaluated at the logged joint position.

Writes, under --out (default results/unknown_priors/): results.jsonl / results.json (records, plus
the distance between the gripper and the handle at the end and its maximum over the episode, mm),
results.md, logs/OBJECT.npz, paths.npz (``OBJECT_true``: the model's handle path, m, world, on
``OBJECT_s``; ``OBJECT_handle``: the handle at each logged sample) and unknown_priors.png:
top, side and front views of the true path, the handle's and the gripper's measured paths, and
the joint position over time.

Exit status: 0 when every episode ran (whatever the task outcome), 1 if one raised, 2 on bad
arguments.

Command (full length):

    python diagrams/unknown_priors.py --simulation_time 90
"""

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
from tacman_drake.objects import ObjectKinematics
from tacman_drake.catalog import load_scenario

FIGURE = Path(__file__).resolve().parents[1] / "analysis" / "plot_experiment.py"
EXPERIMENT = "unknown_priors"
OBJECTS = ("ice_machine", "vise")


def true_path(params, reached: float = 0.0, n: int = 121):
    """(s, p_WH(s)) from the closed state to 1.5 × the success threshold or 1.1 × the progress
    ``reached``, whichever is further (within the joint limit)."""
    kin = ObjectKinematics(params)
    s_max = min(max(1.5 * kin.target, 1.1 * reached), params.joint_upper_limit)
    s = np.linspace(0.0, s_max, n)
    return s, np.array([kin.X_WH(x).translation() for x in s])


def handle_path(params, q: np.ndarray) -> np.ndarray:
    """The handle centre at each logged joint position (ground truth through the model)."""
    kin = ObjectKinematics(params)
    return np.array([kin.X_WH(float(x)).translation() for x in q])


def main(argv=None) -> int:
    parser = experiment_parser(__doc__, EXPERIMENT, OBJECTS, simulation_time=90.0, per="object")
    args = parser.parse_args(argv)

    scs = {obj: load_scenario(obj) for obj in args.objects}
    cases = [{"case": obj, "object": obj, "method": args.method, "scenario": scs[obj],
              "simulation_time": args.simulation_time, "stop_on_success": args.stop_on_success,
              "info": {"direction_G": list(scs[obj].controller.direction_G)}}
             for obj in args.objects]
    records = run_cases(EXPERIMENT, cases, args.out, html=args.html,
                        workers=args.workers, backend=args.backend, table_only=args.table_only)
    paths = {}
    for obj in args.objects:
        reached = max([r.get("progress") or 0.0 for r in records if r["object"] == obj] + [0.0])
        paths[f"{obj}_s"], paths[f"{obj}_true"] = true_path(scs[obj].object, reached)
    for rec in records:
        log_file = args.out / "logs" / f"{rec['case']}.npz"
        if rec.get("termination") == "error" or not log_file.is_file():
            continue
        log = load_log(log_file)
        h = handle_path(scs[rec["object"]].object, log["q_object"])
        paths[f"{rec['case']}_handle"] = h
        gap = np.linalg.norm(log["X_WG_measured"][:, :3, 3] - h, axis=1)
        rec["gripper_handle_gap_end_mm"] = round(1e3 * float(gap[-1]), 3)
        rec["gripper_handle_gap_max_mm"] = round(1e3 * float(gap.max()), 3)
    columns = [c for c in COMMON_COLUMNS if c[0] != "method"] + [
        ("gripper–handle gap end / max (mm)",
         lambda r: None if "gripper_handle_gap_end_mm" not in r else
         f"{r['gripper_handle_gap_end_mm']:.1f} / {r['gripper_handle_gap_max_mm']:.1f}")]
    command = experiment_command(EXPERIMENT, argv)
    return finish(EXPERIMENT, args.out, records, command=command, simulation_time=args.simulation_time,
                  columns=columns, paths=paths, figure=None if args.table_only else FIGURE,
                  expected=len(cases))


if __name__ == "__main__":
    sys.exit(run_script(main))
