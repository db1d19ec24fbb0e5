"""Fig. 15 (§VI-B, imperfect initial grasp and misaligned preliminary direction) in simulation.

Tac-Man needs a stable initial contact C_1 and a rough direction, not a precise one. A drawer
and a door (``cabinet_left``) are opened from

* ``offset``: a grasp 8 mm off-centre along the bar (G y) and 5 mm deeper along the approach
  axis (G z, towards the front; the bar is 15 mm deep, so it sits off-centre on the pad's marker
  grid), ``grasp.offset_G = [0, 0.008, 0.005]`` m;
* ``dir20`` / ``dir30``: the preliminary direction r = −z_G ("straight back") rotated by 20° /
  30° about the pinch axis x_G, ``controller.direction_G = [0, sin θ, −cos θ]``. +θ turns r
  towards +y_G = world −y: for the drawer that is θ off its axis; for the left-hinged door,
  whose handle starts moving 11° towards world +y, it is θ + 11° off the handle's path;
* ``offset_dir30``: both at once;
* ``nominal``: the centred grasp and r = −z_G, for reference.

Not expressible with the scenario's fields, hence not run: an offset along the pinch axis x_G
(the parallel fingers are coupled symmetric about G, so an off-centre pinch would put one pad
into the bar at the start; a real gripper would drag the handle or the arm would comply) and a
rotated initial grasp (``grasp.offset_G`` is a translation only).

Writes, under --out (default results/imperfect_grasp/): results.jsonl / results.json (records,
plus the angle between the first commanded execution step and the handle's true path at the
start, and between it and r; the grasp's initial offset from the handle centre in G, mm),
results.md, logs/CASE.npz, paths.npz (``OBJECT_true``: the handle's path
from the kinematic model, m, world) and imperfect_grasp.png: the joint position over time and
the gripper paths (top view) for each case.

Exit status: 0 when every episode ran (whatever the task outcome), 1 if one raised, 2 on bad
arguments.

Command (full length):

    python diagrams/imperfect_grasp.py --simulation_time 90 --stop_on_success
"""

import math
import sys
from pathlib import Path

import numpy as np

from tacman_drake.episode_log import load_log
from tacman_drake.schema import Stage
from tacman_drake.batch.experiments import (
    COMMON_COLUMNS,
    case_list,
    experiment_command,
    experiment_parser,
    finish,
    run_cases,
    run_script,
)
from tacman_drake.objects import ObjectKinematics
from tacman_drake.catalog import load_scenario

FIGURE = Path(__file__).resolve().parents[1] / "analysis" / "plot_experiment.py"
EXPERIMENT = "imperfect_grasp"
OBJECTS = ("drawer", "cabinet_left")
OFFSET_G = [0.0, 0.008, 0.005]  # m, in G: 8 mm along the bar, 5 mm along the approach axis
VARIANTS = {  # name: (offset_G, rotation of r about x_G in degrees)
    "nominal": ([0.0, 0.0, 0.0], 0.0),
    "offset": (OFFSET_G, 0.0),
    "dir20": ([0.0, 0.0, 0.0], 20.0),
    "dir30": ([0.0, 0.0, 0.0], 30.0),
    "offset_dir30": (OFFSET_G, 30.0),
}


def direction(theta_deg: float) -> list:
    """r = −z_G rotated by θ about x_G: [0, sin θ, −cos θ]."""
    th = math.radians(theta_deg)
    return [0.0, round(math.sin(th), 12), round(-math.cos(th), 12)]


def first_execution_direction(log, min_step: float = 50e-6) -> np.ndarray | None:
    """Unit vector, in G, of the first commanded execution step: the command's translation
    between the first two consecutive EXECUTE samples that moved it ≥ ``min_step`` m (the
    first execution stage comes before any cycle, so r has not been adapted yet); None if
    there is none."""
    stage, X = log["stage"], log["X_WG_command"]
    for i in np.flatnonzero((stage[:-1] == Stage.EXECUTE) & (stage[1:] == Stage.EXECUTE)):
        d_W = X[i + 1][:3, 3] - X[i][:3, 3]
        if np.linalg.norm(d_W) >= min_step:
            return X[i][:3, :3].T @ d_W / np.linalg.norm(d_W)
    return None


def angle_deg(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def main(argv=None) -> int:
    parser = experiment_parser(__doc__, EXPERIMENT, OBJECTS, simulation_time=90.0, per="episode")
    parser.add_argument("--variants", type=case_list(tuple(VARIANTS)), default=list(VARIANTS),
                        help=f"comma-separated subset of {','.join(VARIANTS)} (default all)")
    args = parser.parse_args(argv)

    cases, paths, truth = [], {}, {}
    for obj in args.objects:
        base = load_scenario(obj)
        kin = ObjectKinematics(base.object)
        s = np.linspace(0.0, 1.2 * kin.target, 121)
        paths[f"{obj}_true"] = np.array([kin.X_WH(x).translation() for x in s])
        X0 = kin.X_WH(0.0)
        tangent_W = (kin.X_WH(1e-4).translation() - X0.translation()) / 1e-4
        truth[obj] = tangent_W / np.linalg.norm(tangent_W)
        for v in args.variants:
            offset, theta = VARIANTS[v]
            r = direction(theta)
            scenario = load_scenario(obj, overlays=[{"name": f"{obj}_{v}", "grasp.offset_G": list(offset),
                                                     "controller.direction_G": r}])
            cases.append({"case": f"{obj}_{v}", "object": obj, "method": args.method, "scenario": scenario,
                          "simulation_time": args.simulation_time, "stop_on_success": args.stop_on_success,
                          "info": {"variant": v, "offset_G_mm": [1e3 * x for x in offset],
                                   "direction_rotation_deg": theta, "direction_G": r}})
    records = run_cases(EXPERIMENT, cases, args.out, html=args.html,
                        workers=args.workers, backend=args.backend, table_only=args.table_only)
    for rec in records:
        log_file = args.out / "logs" / f"{rec['case']}.npz"
        if rec.get("termination") == "error" or not log_file.is_file():
            continue
        log = load_log(log_file)
        d_G = first_execution_direction(log)
        R_WG0 = log["X_WG_measured"][0][:3, :3]
        true_G = R_WG0.T @ truth[rec["object"]]
        rec["true_path_vs_straight_back_deg"] = round(angle_deg(true_G, [0, 0, -1]), 2)
        if d_G is not None:
            rec["first_execution_vs_r_deg"] = round(angle_deg(d_G, rec["direction_G"]), 2)
            rec["first_execution_vs_true_path_deg"] = round(angle_deg(d_G, true_G), 2)
        p_GH = R_WG0.T @ (paths[f"{rec['object']}_true"][0] - log["X_WG_measured"][0][:3, 3])
        rec["initial_grasp_offset_mm"] = [round(-1e3 * x, 3) for x in p_GH]  # handle → G, in G
    columns = [("case", "case"), ("offset_G (mm)", "offset_G_mm"),
               ("r rotated (°)", "direction_rotation_deg"),
               ("first execution vs true path (°)", "first_execution_vs_true_path_deg")] + \
        [c for c in COMMON_COLUMNS if c[0] not in ("case", "method")]
    command = experiment_command(EXPERIMENT, argv)
    return finish(EXPERIMENT, args.out, records, command=command, simulation_time=args.simulation_time,
                  columns=columns, paths=paths, figure=None if args.table_only else FIGURE,
                  expected=len(cases))


if __name__ == "__main__":
    sys.exit(run_script(main))
