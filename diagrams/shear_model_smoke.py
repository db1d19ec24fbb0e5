"""The smoke suite (one object per category) with a chosen gel shear model (issue 13).

`tacman-drake eval` takes its scenarios from the library as they are; this script runs the same
``smoke`` objects with ``gripper.gel.shear_model`` overridden, one episode at a time
(``run_episode(..., stop_on_success=True)``), and writes one JSON record per line.

Usage:
  python diagrams/shear_model_smoke.py [--shear_model distributed] [--methods tacman,servo]
      [--out results/smoke_distributed.jsonl]
"""

import argparse
import json
import sys
from pathlib import Path

from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode
from tacman_drake.library import suite_names


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shear_model", choices=("rigid", "distributed"), default="distributed")
    parser.add_argument("--methods", default="tacman,servo")
    parser.add_argument("--only", default=None, help="comma list of scenario names (default: the smoke suite)")
    parser.add_argument("--out", type=Path, default=Path("results/smoke_distributed.jsonl"))
    args = parser.parse_args(argv)
    names = args.only.split(",") if args.only else suite_names("smoke")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    ok = True
    with open(args.out, "a") as f:
        for method in args.methods.split(","):
            for name in names:
                scenario = load_scenario(name)
                scenario.gripper.gel.shear_model = args.shear_model
                record = run_episode(scenario, method, stop_on_success=True)
                record["shear_model"] = args.shear_model
                f.write(json.dumps(record) + "\n")
                f.flush()
                ok &= bool(record["success"])
                print(f"{method:7s} {name:12s} success {record['success']!s:5s} SR_W {record['sr_w']:.3f} "
                      f"t {record['sim_time_s']:.2f} s  RTF {record['rtf']:.3f}  slip {record['max_slip_mm']:.2f} mm",
                      flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
