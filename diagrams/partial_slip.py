"""Partial slip on the distributed gel pad (issue 13): a sphere pressed into the pad, then a ramped
tangential force and, separately, a ramped torque, until gross slip.

Each run is tacman_drake.studies.partial_slip.run_partial_slip of a PartialSlipParams (the
scenario's gripper with gripper.gel.shear_model = distributed, a rigid sphere on a force-controlled
chain, 3 ms SAP). A cell sticks while its contact force stays inside the friction cone
(|F_t| < 0.98·μ·F_n, the solver's force); prints the stuck fraction of the contact cells against
Q/Q_lim next to the brush model's and Cattaneo–Mindlin's (c/a)² = (1 − Q/μP)^(2/3), then one line
of strict JSON (a non-finite value, e.g. the twist's brush column or a gross slip never reached,
is null). Saves the time series to --out (.npz) for analysis/plot_partial_slip.py.

Usage:
  python diagrams/partial_slip.py [--normal_force 8] [--radius 0.02] [--scenario drawer]
      [--out results/partial_slip.npz]
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tacman_drake.catalog import load_scenario
from tacman_drake import io
from tacman_drake.io import atomic_output
from tacman_drake.studies.partial_slip import PartialSlipParams, run_partial_slip, summarize


def json_line(summary) -> str:
    """The summary as one compact line of strict JSON (RFC 8259: no NaN/Infinity; null instead)."""
    return io.json_line(summary, compact=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--normal_force", type=float, default=8.0, help="N")
    parser.add_argument("--radius", type=float, default=0.02, help="sphere radius, m")
    parser.add_argument("--ramp_time", type=float, default=0.6, help="s")
    parser.add_argument("--scenario", default="drawer", help="scenario whose gripper (gel) is used")
    parser.add_argument("--out", type=Path, default=Path("results/partial_slip.npz"))
    args = parser.parse_args(argv)
    if not (args.normal_force > 0 and args.radius > 0 and args.ramp_time > 0):
        print("--normal_force, --radius and --ramp_time must be > 0", file=sys.stderr)
        return 2
    gripper = load_scenario(args.scenario).gripper
    gripper.gel.shear_model = "distributed"
    arrays, summary = {}, {}
    for load in ("shear", "twist"):
        r = run_partial_slip(PartialSlipParams(gripper=gripper, load=load, normal_force=args.normal_force,
                                               radius=args.radius, ramp_time=args.ramp_time))
        s = summarize(r, gripper.gel)
        summary[load] = s
        q = r.Q / r.cells_limit(gripper.gel)
        arrays.update({f"{load}_t": r.t, f"{load}_q": q, f"{load}_stuck": r.stuck(),
                       f"{load}_touching": r.touching, f"{load}_contact": r.contact,
                       f"{load}_depth": r.depth, f"{load}_t_ramp": r.t_ramp})
        print(f"[{load}] {s['contact_cells']} contact cells, Q_lim = {s['limit']:.4g} "
              f"({'N' if load == 'shear' else 'N·m'}), gross slip at Q/Q_lim = {s['gross_slip_q']:.3f}, "
              f"{s['wall_time']:.1f} s wall")
        print("   Q/Q_lim  stuck (measured)  brush   Cattaneo–Mindlin (c/a)²")
        for k, qk in enumerate(s["q"]):
            print(f"   {qk:6.2f}  {s['measured'][k]:15.3f}  {s['brush'][k]:6.3f}  "
                  f"{s['cattaneo_mindlin'][k]:8.3f}")
    arrays["summary_json"] = np.array(json.dumps(summary))
    arrays["cells"] = gripper.gel.cells
    with atomic_output(args.out) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    print(f"saved {args.out}")
    print(json_line(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
