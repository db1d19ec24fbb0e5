"""Fig. 10 (§IV-E, manipulation under obsolescent priors) in simulation.

Mid-task, the environment pushes the object's base, so the door's hinge axis really moves and
the drawer's opening direction really yaws: any model fixed before the push is obsolete.

The object stands on a support instead of being welded (``object.base_mount: sliding``,
tacman_drake.objects.articulated): a free 20 kg carcass (``--base_mass``) on four ball feet
with Coulomb friction μ = 0.3 (``--base_mu``; sliding needs μ·m·g = 59 N), translating in x, y
(and z on its feet) and yawing. The push (``object.base_push``, applied by the station's
``BasePush`` system as an ExternallyAppliedSpatialForce on the carcass): ``--push_force`` N
(default 60) along world +y at the carcass's back right corner (carcass frame [t + depth,
−width/2, 0] = [0.42, −0.20, 0] m: the side face, at the back), from ``--push_time`` s (default
8) for ``--push_duration`` s (default 0.5; 50 ms ramps), for every episode the same. Nothing is
pinned: the carcass slides only as far as the push beats the feet's friction and the grasp, and
stays there. The evaluator's progress is the object's joint position *relative to the carcass*,
which stays meaningful when the base moves.

Episodes: Tac-Man and the pre-planned baseline (its model is the true one *before* the push:
it keeps following the old arc / line) on a left-hinged door and a drawer. The baseline's
handle speed is slowed to 10 mm/s (``run.pull_speed``; default 40) so that the push lands
mid-task for it too (it would otherwise finish the door at t ≈ 6.6 s, before the push);
Tac-Man's own pace is 8–20 mm/s. ``--controls`` adds a Tac-Man run without the push on the same
sliding mount (the base's drift under the task's own forces alone).

Writes, under --out (default results/obsolescent_priors/): results.jsonl / results.json (the
result record of tacman_drake.evaluation.run_episode — same definitions — plus the base's
displacement: final and max |Δp| in the plane, mm, final yaw, deg, and the handle's), results.md,
logs/CASE.npz (EpisodeLog), paths.npz (``CASE_t``, ``CASE_base_xyyaw``: the carcass's planar
pose, m, m, rad, at every logged sample; ``OBJECT_true``: the handle's path before the push,
``CASE_true_after``: the same path on the carcass where the push left it) and
obsolescent_priors.png: joint position and base displacement over time (push shaded) and a top
view of the handle's path before and after the push with each method's gripper path.

Each episode is tacman_drake.evaluation.run_episode (the station with the push inside, the
method plugged in) with a ``monitor`` that samples the carcass's planar joint and the handle at
every monitor sample.

Exit status: 0 when every episode ran (whatever the task outcome), 1 if one raised, 2 on bad
arguments.

Command (full length):

    python diagrams/obsolescent_priors.py --simulation_time 60 --controls
"""

import math
import sys
from pathlib import Path

import numpy as np

from tacman_drake.batch.experiments import (
    COMMON_COLUMNS,
    case_list,
    experiment_command,
    experiment_parser,
    finish,
    positive_float,
    run_cases,
    run_script,
)
from tacman_drake.evaluation import CONTACT_EPSILON, run_episode
from tacman_drake.objects import ObjectKinematics
from tacman_drake.catalog import load_scenario

FIGURE = Path(__file__).resolve().parents[1] / "analysis" / "plot_experiment.py"
EXPERIMENT = "obsolescent_priors"
OBJECTS = ("cabinet_left", "drawer")
METHODS = ("tacman", "servo", "preplanned")
BASELINE_PULL_SPEED = 0.01  # m/s


def make_scenario(obj: str, method: str, args, push: bool):
    o = load_scenario(obj).object
    point = [o.front_thickness + o.carcass_depth, -o.front_width / 2, 0.0]  # the carcass's back corner
    cell = {"name": f"{obj}_{method}" + ("" if push else "_no_push"),
            "object.base_mount": "sliding", "object.base_mass": args.base_mass,
            "object.base_mu": args.base_mu,
            "object.base_push.force": [0.0, args.push_force, 0.0], "object.base_push.point": point,
            "object.base_push.start_time": args.push_time,
            "object.base_push.duration": args.push_duration if push else 0.0}
    if method == "preplanned":
        cell["run.pull_speed"] = BASELINE_PULL_SPEED
    return load_scenario(obj, overlays=[cell])


def run_monitored_episode(scenario, method: str, *, simulation_time: float, stop_on_success: bool,
                          log_path=None, html_path=None, progress=None) -> tuple[dict, dict]:
    """One episode of tacman_drake.evaluation.run_episode, sampling the carcass too.

    Returns (record, series): run_episode's record (same success rule and slip measure) plus the
    base's displacement; series: ``t`` and ``base_xyyaw`` (T, 3), one row per monitor sample.
    """
    ts, poses, seen = [], [], {}

    def monitor(t, view):  # the evaluator's ground truth: the carcass's planar joint, the handle
        plant, pc = view.plant, view.plant_context
        planar = plant.GetJointByName("base_planar", view.info.object_instance)
        xy = planar.get_translation(pc)
        p_WH = plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName("handle", view.info.object_instance))
        seen.setdefault("p_WH0", p_WH.translation())
        seen["p_WH"] = p_WH.translation()
        seen["markers"] = [view.station.GetOutputPort(f"markers_{side}").Eval(view.station_context)
                           .reshape(-1, 3) for side in ("left", "right")]
        if t > 0.0:
            ts.append(t)
            poses.append([xy[0], xy[1], planar.get_rotation(pc)])

    record = run_episode(scenario, method, simulation_time=simulation_time,
                         stop_on_success=stop_on_success, log_path=log_path, html_path=html_path,
                         progress=progress, monitor=monitor)
    poses = np.array(poses)
    disp = np.hypot(poses[:, 0], poses[:, 1])
    push = scenario.object.base_push
    record.update({
        "push": {"force_N": list(push.force), "point_m": list(push.point),
                 "start_time_s": push.start_time, "duration_s": push.duration,
                 "ramp_time_s": push.ramp_time,
                 "impulse_Ns": round(float(np.linalg.norm(push.force))
                                     * max(push.duration - push.ramp_time, 0.0), 4)},
        "base_mass_kg": scenario.object.base_mass, "base_mu": scenario.object.base_mu,
        "base_disp_end_mm": round(1e3 * float(disp[-1]), 3),
        "base_disp_max_mm": round(1e3 * float(disp.max()), 3),
        "base_xy_end_mm": [round(1e3 * float(x), 3) for x in poses[-1, :2]],
        "base_yaw_end_deg": round(math.degrees(float(poses[-1, 2])), 4),
        "handle_disp_end_mm": round(1e3 * float(np.linalg.norm(seen["p_WH"] - seen["p_WH0"])), 2),
        "final_contact_markers": [int(np.sum(m[:, 0] >= CONTACT_EPSILON)) for m in seen["markers"]],
    })
    i_push = np.searchsorted(ts, push.start_time)
    if push.active and i_push < len(ts):
        before = np.hypot(*(poses[max(i_push - 1, 0), :2]))
        record["base_disp_before_push_mm"] = round(1e3 * float(before), 3)
    return record, {"t": np.array(ts), "base_xyyaw": poses}


def run_case_monitored(spec: dict) -> dict:
    """The batch runner's job for one case: :func:`run_monitored_episode`, the carcass's series
    saved beside the episode log (LOGS/CASE_base.npz: ``t``, ``base_xyyaw``)."""
    from tacman_drake.evaluation import stderr_progress
    from tacman_drake.io import atomic_output

    progress = stderr_progress(spec["case"]) if spec["progress"] else None
    try:
        record, series = run_monitored_episode(
            spec["config"], spec["method"], simulation_time=spec["simulation_time"],
            stop_on_success=spec["stop_on_success"], log_path=spec["log_path"], html_path=spec["html_path"],
            progress=progress)
    finally:
        if progress is not None:
            progress.close()
    with atomic_output(Path(spec["log_path"]).with_name(f"{spec['case']}_base.npz")) as tmp, \
            open(tmp, "wb") as f:
        np.savez_compressed(f, **series)
    return record


def moved_path(path: np.ndarray, origin_xy, dxy, yaw: float) -> np.ndarray:
    """World points fixed on the carcass, after the carcass (planar joint at ``origin_xy``, the
    front's outer-face centre) moved by ``dxy`` [m] and yawed by ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    out = np.array(path, dtype=float)
    o = np.asarray(origin_xy, dtype=float)
    out[:, :2] = (out[:, :2] - o) @ R.T + o + np.asarray(dxy, dtype=float)
    return out


def main(argv=None) -> int:
    parser = experiment_parser(__doc__, EXPERIMENT, OBJECTS, simulation_time=60.0, per="episode",
                               tactile_method=False)
    parser.add_argument("--methods", type=case_list(METHODS), default=["tacman", "preplanned"],
                        help=f"comma-separated subset of {','.join(METHODS)} (default tacman,preplanned)")
    parser.add_argument("--controls", action="store_true",
                        help="also run Tac-Man on the sliding mount without the push")
    parser.add_argument("--push_force", type=positive_float, default=60.0,
                        help="push force along world +y, N (default 60)")
    parser.add_argument("--push_time", type=float, default=8.0, help="push start, s (default 8)")
    parser.add_argument("--push_duration", type=positive_float, default=0.5,
                        help="push duration, s (default 0.5; ≥ 0.1 for the 50 ms ramps)")
    parser.add_argument("--base_mass", type=positive_float, default=20.0,
                        help="carcass mass, kg (default 20)")
    parser.add_argument("--base_mu", type=float, default=0.3,
                        help="friction of the feet on the support (default 0.3)")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.push_time) and args.push_time >= 0):
        parser.error(f"--push_time must be >= 0, got {args.push_time}")
    if not (math.isfinite(args.base_mu) and args.base_mu >= 0):
        parser.error(f"--base_mu must be >= 0, got {args.base_mu}")
    if args.push_duration < 0.1:
        parser.error(f"--push_duration must be >= 0.1 s (two 50 ms ramps), got {args.push_duration}")

    cases = [(obj, m, True) for obj in args.objects for m in args.methods]
    if args.controls:
        cases += [(obj, "tacman", False) for obj in args.objects]
    specs = []
    for obj, method, push in cases:
        scenario = make_scenario(obj, method, args, push)
        specs.append({"case": scenario.name, "object": obj, "method": method, "scenario": scenario,
                      "simulation_time": args.simulation_time, "stop_on_success": args.stop_on_success,
                      "info": {"pushed": push}})
    records = run_cases(EXPERIMENT, specs, args.out, html=args.html, workers=args.workers,
                        backend=args.backend, table_only=args.table_only,
                        runner=run_case_monitored)
    paths = {}
    for rec in records:
        series = args.out / "logs" / f"{rec['case']}_base.npz"
        if rec.get("termination") != "error" and series.is_file():
            with np.load(series) as s:
                paths[f"{rec['case']}_t"] = s["t"]
                paths[f"{rec['case']}_base_xyyaw"] = s["base_xyyaw"]
    for obj in args.objects:
        o = load_scenario(obj).object
        kin = ObjectKinematics(o)
        s = np.linspace(0.0, 1.2 * kin.target, 121)
        true = np.array([kin.X_WH(x).translation() for x in s])
        paths[f"{obj}_true"] = true
        for rec in records:  # the handle's path on the carcass where the push left it
            if rec["object"] == obj and rec.get("pushed") and "base_xy_end_mm" in rec:
                paths[f"{rec['case']}_true_after"] = moved_path(
                    true, (o.x_front, o.y_center), 1e-3 * np.array(rec["base_xy_end_mm"]),
                    math.radians(rec["base_yaw_end_deg"]))
    columns = COMMON_COLUMNS[:2] + [("pushed", lambda r: "yes" if r.get("pushed") else "no")] + \
        COMMON_COLUMNS[2:] + [
            ("base |Δp| end / max (mm)", lambda r: None if "base_disp_end_mm" not in r else
             f"{r['base_disp_end_mm']:.1f} / {r['base_disp_max_mm']:.1f}"),
            ("base yaw end (°)", "base_yaw_end_deg"),
            ("markers in contact at the end (L, R)", "final_contact_markers")]
    extra = {"push": {"force_N": args.push_force, "start_time": args.push_time,
                      "duration": args.push_duration, "direction": "+y world",
                      "point": "carcass back right corner [t + depth, -width/2, 0]"},
             "base_mass_kg": args.base_mass, "base_mu": args.base_mu,
             "baseline_pull_speed_m_s": BASELINE_PULL_SPEED}
    command = experiment_command(EXPERIMENT, argv)
    notes = (f"Push: {args.push_force:g} N along world +y at the carcass's back right corner, "
             f"t = {args.push_time:g}–{args.push_time + args.push_duration:g} s (50 ms ramps); carcass "
             f"{args.base_mass:g} kg on feet with μ = {args.base_mu:g} (sliding needs "
             f"{args.base_mu * args.base_mass * 9.81:.0f} N).\n")
    return finish(EXPERIMENT, args.out, records, command=command, simulation_time=args.simulation_time,
                  columns=columns, extra=extra, figure=None if args.table_only else FIGURE,
                  expected=len(specs), paths=paths, notes=notes)


if __name__ == "__main__":
    sys.exit(run_script(main))
