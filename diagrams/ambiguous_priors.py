"""Fig. 7 (§IV-B, manipulation under ambiguous priors) in simulation.

Four objects whose fronts and handle are identical — a drawer (prismatic) and doors hinged on
the left, the right and the bottom edge (``FRONT_KINDS``) — are opened by Tac-Man from the SAME
initial grasp (the robot's start pose is the same: the handle is at the same place on every
front) and with the SAME preliminary direction, r = −z_G ("pull straight back"). Nothing but the
articulation differs; the script checks that the four start grasps coincide before it runs.

Writes, under --out (default results/ambiguous_priors/): results.jsonl / results.json (one
result record per object: final joint position, success, cycles, time to success, termination,
max slip), results.md (the table), logs/OBJECT.npz (episode logs; ``python
analysis/plot_episode.py logs/OBJECT.npz -o OBJECT.png`` draws one in detail) and
ambiguous_priors.png: the joint position over time, one panel per object, execute / recover
stages shaded. Progress on stderr; the table and "wrote ..." on stdout.

``--arm_base``: ``default`` is the package's arm placement ([-0.2, 0.15, 0] m, yaw 0.3 rad,
chosen for the left door); ``centred`` stands the robot in front of the fronts' centre
([-0.15, 0, 0] m, yaw 0), the same for all four objects. From the default placement the frontal
grasp of the right-hinged door has no IK solution beyond ≈ 47° (the handle swings away from
the arm's side): the arm stops there while the controller's command runs on, until
``controller.travel_budget``. From the centred placement the grasp along each door's swing is
reachable to 65° (left, right) and 70° (bottom), the drawer's whole stroke.

Exit status: 0 when every episode ran (whatever the task outcome), 1 if one raised, 2 on bad
arguments.

Command (full length, ≈ 4 min wall at real time, one episode at a time):

    python diagrams/ambiguous_priors.py --simulation_time 60
    python diagrams/ambiguous_priors.py --simulation_time 60 --arm_base centred \\
        --out results/ambiguous_priors_centred
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np

from tacman_drake.batch.experiments import (COMMON_COLUMNS, experiment_command, experiment_parser, finish,
                                            run_cases, run_script)
from tacman_drake.objects import FRONT_KINDS, ObjectParams
from tacman_drake.scenario import Scenario
from tacman_drake.arm import initial_grasp_pose

FIGURE = Path(__file__).resolve().parents[1] / "analysis" / "plot_experiment.py"
EXPERIMENT = "ambiguous_priors"
ARM_BASES = {  # base_xyz (m), base_yaw (rad)
    "default": (None, None),
    "centred": ([-0.15, 0.0, 0.0], 0.0),
}


def scenarios(arm_base: str) -> dict:
    """One scenario per front kind: the package defaults, only object.kind differs."""
    out = {}
    for kind in FRONT_KINDS:
        s = Scenario(name=kind, object=ObjectParams(kind=kind))
        xyz, yaw = ARM_BASES[arm_base]
        if xyz is not None:
            s = dataclasses.replace(s, arm=dataclasses.replace(s.arm, base_xyz=list(xyz), base_yaw=yaw))
        out[kind] = s
    return out


def check_same_start(scs: dict) -> np.ndarray:
    """The initial grasp pose X_WG1 (4×4), identical for every object; ValueError otherwise."""
    poses = {k: initial_grasp_pose(s).GetAsMatrix4() for k, s in scs.items()}
    first = next(iter(poses.values()))
    for k, X in poses.items():
        if not np.allclose(X, first, atol=1e-9):
            raise ValueError(f"{k}: start grasp differs from {next(iter(poses))}'s")
    directions = {tuple(s.controller.direction_G) for s in scs.values()}
    if len(directions) != 1:
        raise ValueError(f"preliminary directions differ: {directions}")
    return first


def main(argv=None) -> int:
    parser = experiment_parser(__doc__, EXPERIMENT, FRONT_KINDS, simulation_time=60.0, per="object",
                               stop_help="end an episode at success (default: run until the controller "
                                         "stops or the time cap, to show each object's final state)")
    parser.add_argument("--arm_base", choices=sorted(ARM_BASES), default="default",
                        help="arm placement, the same for every object (default: the package's)")
    args = parser.parse_args(argv)

    scs = scenarios(args.arm_base)
    X_WG1 = check_same_start(scs)
    cases = [{"case": k, "object": k, "method": args.method, "scenario": scs[k],
              "simulation_time": args.simulation_time, "stop_on_success": args.stop_on_success,
              "info": {"arm_base": args.arm_base}}
             for k in args.objects]
    records = run_cases(EXPERIMENT, cases, args.out, html=args.html,
                        workers=args.workers, backend=args.backend, table_only=args.table_only)
    columns = [c for c in COMMON_COLUMNS if c[0] != "method"]
    s0 = next(iter(scs.values()))
    extra = {"X_WG1": X_WG1.tolist(), "direction_G": list(s0.controller.direction_G),
             "arm_base_xyz": list(s0.arm.base_xyz), "arm_base_yaw": s0.arm.base_yaw}
    command = experiment_command(EXPERIMENT, argv)
    notes = (f"Same start grasp X_WG1 at {np.round(X_WG1[:3, 3], 4).tolist()} m and preliminary "
             f"direction r_G = {list(s0.controller.direction_G)} for every object; arm base "
             f"{list(s0.arm.base_xyz)} m, yaw {s0.arm.base_yaw} rad.\n")
    return finish(EXPERIMENT, args.out, records, command=command, simulation_time=args.simulation_time,
                  columns=columns, extra=extra, figure=None if args.table_only else FIGURE,
                  expected=len(cases), notes=notes)


if __name__ == "__main__":
    sys.exit(run_script(main))
