"""Partial slip of the layer marker field against Cattaneo–Mindlin (issue 21): a sphere's contact on
the rigid pad's gel, handed to the layer readout's contact solve with a growing tangential force.

For each normal force P the layer's stuck fraction at Q = q·μP is set beside Cattaneo–Mindlin's
(c/a)² = (1 − q)^(2/3) (tacman_drake.studies.partial_slip.layer_stuck_fractions: the readout's own
solve on its influence functions, no simulation). Prints one table row per (P, q), writes the rows
as JSON (--out) and a markdown table (--table), both whole or not at all.

Usage:
  python diagrams/layer_partial_slip.py [--normal_forces 4,8,12] [--radius 0.02]
      [--out docs/results/layer_partial_slip.json] [--table docs/results/layer_partial_slip.md]
"""

import argparse
import json
import sys
from pathlib import Path

from tacman_drake.catalog import load_scenario
from tacman_drake.io import output_path_problem, json_line, write_text_atomic
from tacman_drake.studies.partial_slip import layer_stuck_fractions

TITLE = "Partial slip of the layer marker field against Cattaneo–Mindlin"


def table(runs: list, command: str, source: str = "") -> str:
    """The markdown table of ``runs``; ``source``: the JSON's file name, named in the title (so
    tests/test_committed_tables.py can regenerate a committed table from it)."""
    lines = [f"### {TITLE}" + (f": from {source}" if source else ""), "",
             f"`{command}`: the layer's stuck nodes over the nodes the sphere presses "
             f"({runs[0]['node_spacing_mm']:g} mm nodes) at "
             "Q = q·μP, against (c/a)² = (1 − q)^(2/3).", "",
             "| P (N) | contact radius (mm) | pressed nodes | " + " | ".join(
                 f"q {row['q']:g}" for row in runs[0]["rows"]) + " |",
             "|---|---|---|" + "---|" * len(runs[0]["rows"])]
    for run in runs:
        lines.append(f"| {run['normal_force']:g} | {run['contact_radius_mm']:.1f} | {run['pressed_nodes']} | "
                     + " | ".join(f"{row['stuck_fraction']:.3f} ({row['difference']:+.3f})"
                                  for row in run["rows"]) + " |")
    lines += ["", "Each cell: the layer's stuck fraction (its difference from Cattaneo–Mindlin's). "
              "Cattaneo–Mindlin: " + ", ".join(f"q {row['q']:g} {row['cattaneo_mindlin']:.3f}"
                                                for row in runs[0]["rows"]) + "."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--normal_forces", default="4,8,12", help="normal forces P, N (comma-separated)")
    parser.add_argument("--radius", type=float, default=0.02, help="sphere radius, m")
    parser.add_argument("--scenario", default="drawer", help="the scenario whose gel is read")
    parser.add_argument("--out", type=Path, default=None, help="the rows as JSON")
    parser.add_argument("--table", type=Path, default=None, help="the markdown table")
    args = parser.parse_args(argv)
    try:
        forces = [float(x) for x in args.normal_forces.split(",") if x.strip()]
    except ValueError:
        forces = []
    if not forces:
        parser.error(f"--normal_forces: expected comma-separated numbers, got {args.normal_forces!r}")
    problem = output_path_problem(args.out, args.table)  # a bad output path is said now, not after the run
    if problem:
        parser.error(problem)
    try:
        gel = load_scenario(args.scenario).gel
        runs = [layer_stuck_fractions(gel, P, args.radius) for P in forces]
    except ValueError as e:
        parser.error(str(e))
    for run in runs:
        for row in run["rows"]:
            print(f"P {run['normal_force']:4g} N  q {row['q']:.1f}  stuck {row['stuck_fraction']:.3f}  "
                  f"C-M {row['cattaneo_mindlin']:.3f}  ({row['difference']:+.3f})")
    command = "python diagrams/layer_partial_slip.py " + " ".join(sys.argv[1:] if argv is None else argv)
    if args.out is not None:
        write_text_atomic(args.out, json.dumps({"command": command.strip(), "runs": runs}, indent=1) + "\n")
    if args.table is not None:
        write_text_atomic(args.table, table(runs, command.strip(), args.out.name if args.out else ""))
    print(json_line({"runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
