"""FEM cross-check of the hydroelastic gel pad (README "FEM cross-check").

Loads the project's hydroelastic pad (gripper SDF + GelSightSensor) and a Drake DeformableModel
(FEM) pad of the same 24 × 24 × 4 mm gel block with three identical loads, in the pad's sensor
frame S (x = inward normal):

  press  a rigid flat indenter over marker rows 4..6 (S z > 1.5 mm), driven to a known depth;
  shear  a 15 mm square rigid plate pressed with a known normal force, then pulled along S +y
         with a known force (transmitted by Coulomb friction only);
  twist  the same plate and normal force, then a known torque about S x.

Prints a side-by-side table per load (max/mean ΔN, max/mean ΔS, centre vs edge shear, the
Kabsch transform rest → loaded over all markers and over the markers under the loader, the
plate's pose and force, the effective stiffnesses), the FEM run's real-time factor, and one JSON
summary line last. Saves every marker field, time series and the deformed FEM mesh to an .npz
(atomically); draw it with analysis/plot_fem.py.

The FEM pad runs at ~0.005× real time: the default (12×12×3 cells, 2 ms steps, 0.5 s per load)
takes about five minutes. --smoke is a tiny version (coarse mesh, 30 ms) for the tests.

Usage:
  python diagrams/fem_crosscheck.py [--resolution 12x12x3] [--loads press,shear,twist]
      [--simulation_time 0.5] [--out results/fem.npz] [--shear_model rigid|distributed]
      [--marker_field rigid|layer] [--fem_from results/fem.npz] [--smoke]
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from tacman_drake.studies.fem import (
    LOADS,
    FemParams,
    LoadParams,
    load_fem_runs,
    resolution_arg,
    run_crosscheck,
)
from tacman_drake.io import atomic_output, json_line
from tacman_drake.catalog import load_scenario

SMOKE_RESOLUTION = (4, 4, 1)
SMOKE_TIME = 0.03


def parse_loads(text: str) -> tuple:
    loads = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in loads if s not in LOADS]
    if bad or not loads:
        raise argparse.ArgumentTypeError(f"loads must be a comma list of {','.join(LOADS)}; got {text!r}")
    return loads


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--resolution", type=resolution_arg, default=None,
                        help="FEM cells along S y, S z, S x (thickness), e.g. 12x12x3 (default; "
                             "4x4x1 with --smoke)")
    parser.add_argument("--loads", type=parse_loads, default=LOADS,
                        help="comma list of press,shear,twist (default: all)")
    parser.add_argument("--simulation_time", type=float, default=None,
                        help="simulated seconds per load and model (default 0.5; 0.03 with --smoke)")
    parser.add_argument("--time_step", type=float, default=FemParams.time_step,
                        help="FEM plant step, s (the hydroelastic pad uses the station's 3 ms)")
    parser.add_argument("--youngs_modulus", type=float, default=None,
                        help="FEM Young's modulus, Pa (default: the pad's hydroelastic modulus)")
    parser.add_argument("--poissons_ratio", type=float, default=FemParams.poissons_ratio)
    parser.add_argument("--press_depth", type=float, default=LoadParams.press_depth, help="m")
    parser.add_argument("--normal_force", type=float, default=LoadParams.normal_force, help="N")
    parser.add_argument("--shear_force", type=float, default=LoadParams.shear_force, help="N")
    parser.add_argument("--torque", type=float, default=LoadParams.torque, help="N·m")
    parser.add_argument("--plate_size", type=float, default=LoadParams.plate_size, help="m")
    parser.add_argument("--out", type=Path, default=Path("results/fem.npz"))
    parser.add_argument("--scenario", default="drawer",
                        help="built-in scenario or YAML path whose gripper (gel) parameters are tested")
    parser.add_argument("--shear_model", choices=("rigid", "distributed"), default=None,
                        help="gel shear model of the pad under test (default: the scenario's "
                             "gripper.gel.shear_model)")
    parser.add_argument("--marker_field", choices=("rigid", "layer"), default=None,
                        help="marker field of the rigid pad under test (default: the scenario's "
                             "gripper.gel.marker_field)")
    parser.add_argument("--fem_from", type=Path, default=None,
                        help="reuse the FEM pad's results from this earlier --out .npz (same loads "
                             "and FEM parameters) instead of simulating it")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny fast version: 4x4x1 cells, 30 ms per load (for tests)")
    return parser


# ----------------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------------

def _mm(x):
    return f"{1e3 * x:.3f}"


def _vec_mm(v):
    return "(" + ", ".join(f"{1e3 * c:+.3f}" for c in v) + ")"


def table_rows(s: dict, load: str):
    """(label, formatter) rows of the side-by-side table for one load."""
    rows = [
        ("ΔN max / min / mean (mm)",
         lambda d: f"{_mm(d['dN_max'])} / {_mm(d['dN_min'])} / {_mm(d['dN_mean'])}"),
        ("ΔN under / off loader (mm)", lambda d: f"{_mm(d['dN_covered'])} / {_mm(d['dN_uncovered'])}"),
        ("ΔS max / mean (mm)", lambda d: f"{_mm(d['dS_max'])} / {_mm(d['dS_mean'])}"),
        ("ΔS centre / edge ring (mm)", lambda d: f"{_mm(d['dS_centre'])} / {_mm(d['dS_edge'])}"),
        ("Kabsch t, all (mm)", lambda d: _vec_mm(d["kabsch_t"])),
        ("Kabsch rot, all (deg)",
         lambda d: f"{d['kabsch_rot_deg']:.3f} (x {d['kabsch_rotvec_deg'][0]:+.3f})"),
        ("Kabsch t, under loader (mm)", lambda d: _vec_mm(d["kabsch_covered_t"])),
        ("Kabsch rot, under (deg)",
         lambda d: f"{d['kabsch_covered_rot_deg']:.3f} (x {d['kabsch_covered_rotvec_deg'][0]:+.3f})"),
        ("plate depth (mm) / F_n (N)", lambda d: f"{_mm(d['plate_depth'])} / {d['normal_force']:.2f}"),
        ("k_n = F_n/ΔN_under (kN/m)", lambda d: f"{d['k_normal'] / 1e3:.1f}"),
        ("plate depth − ΔN_under (µm)", lambda d: f"{1e6 * d['penetration']:.1f}"),
        ("drift, last 20 % of run (µm)", lambda d: f"{1e6 * d['drift']:.1f}"),
    ]
    if load == "shear":
        rows += [("plate y (mm) / F_t (N)", lambda d: f"{_mm(d['plate_q'][1])} / {d['plate_force'][1]:.2f}"),
                 ("k_t = F_t/ΔS_under (N/m)", lambda d: f"{d['k_shear']:.0f}"),
                 ("slip plate−gel (µm)", lambda d: f"{1e6 * d['slip']:.1f}")]
    if load == "twist":
        rows += [("plate θ (deg) / τ (mN·m)",
                  lambda d: f"{math.degrees(d['plate_q'][3]):.3f} / {1e3 * d['plate_force'][3]:.2f}"),
                 ("k_θ = τ/θ_under (N·m/rad)", lambda d: f"{d['k_twist']:.3f}"),
                 ("slip plate−gel (mrad)", lambda d: f"{1e3 * d['slip']:.2f}")]
    return rows


def print_table(results: dict, out=sys.stdout):
    p = results["params"]
    fem = p["fem"]
    first = next((e for e in results["loads"].values() if "mesh" in e), None)
    mesh_text = (f"{len(first['mesh'].vertices)} vertices, {len(first['mesh'].tets)} tets"
                 if first else "no mesh")
    res = "×".join(str(r) for r in fem["resolution"])
    E = fem["youngs_modulus"] if fem["youngs_modulus"] is not None else p["gel"]["hydroelastic_modulus"]
    print(f"FEM pad: {res} cells ({mesh_text}), E = {E:.3g} Pa, ν = {fem['poissons_ratio']}, "
          f"{fem['material']}, dt {1e3 * fem['time_step']:g} ms.  Hydroelastic pad: project gripper "
          f"+ GelSightSensor, E_h = {p['gel']['hydroelastic_modulus']:.3g} Pa, dt "
          f"{1e3 * p['hydro_time_step']:g} ms.  {p['simulation_time']:g} s per load.", file=out)
    w = 30
    for load, e in results["loads"].items():
        print(f"\n[{load}]", file=out)
        for model, err in e["errors"].items():
            print(f"  {model} FAILED: {err}", file=out)
        if "fem_summary" not in e and "hydro_summary" not in e:
            continue
        print(f"  {'':{w}s} {'FEM':>28s}   {'hydroelastic':>28s}", file=out)
        ref = e.get("fem_summary") or e.get("hydro_summary")
        for label, fmt in table_rows(ref, load):
            cells = []
            for model in ("fem", "hydro"):
                d = e.get(f"{model}_summary")
                try:
                    cells.append(fmt(d) if d else "—")
                except (KeyError, TypeError, IndexError):
                    cells.append("—")
            print(f"  {label:{w}s} {cells[0]:>28s}   {cells[1]:>28s}", file=out)
        if "compare" in e:
            c = e["compare"]
            print(f"  per marker FEM vs hydro: RMS ΔN diff {_mm(c['rms_dN_diff'])} mm, "
                  f"RMS ΔS diff {_mm(c['rms_dS_diff'])} mm, corr(ΔN) {c['corr_dN']:.3f}", file=out)
        line = []
        for model in ("fem", "hydro"):
            if model in e:
                r = e[model]
                line.append(f"{model} {r['wall_time']:.1f} s wall, "
                            f"real-time factor {r['real_time_factor']:.3g}")
        print("  " + "; ".join(line), file=out)


def json_summary(results: dict, wall: float) -> dict:
    out = {"fem_crosscheck": {}, "params": results["params"], "analytic": results["analytic"]}
    keys = ("dN_max", "dN_mean", "dS_max", "dS_mean", "dS_centre", "dS_edge", "kabsch_t",
            "kabsch_rot_deg", "kabsch_covered_t", "kabsch_covered_rot_deg", "plate_depth",
            "normal_force", "k_normal", "k_shear", "k_twist", "slip", "penetration", "drift")
    fem_sim = fem_wall = 0.0
    for load, e in results["loads"].items():
        row = {"errors": e["errors"]}
        for model in ("fem", "hydro"):
            d = e.get(f"{model}_summary")
            if d:
                row[model] = {k: d[k] for k in keys if k in d}
                row[model]["real_time_factor"] = e[model]["real_time_factor"]
        if "compare" in e:
            row["compare"] = e["compare"]
        if "fem" in e:
            fem_sim += results["params"]["simulation_time"]
            fem_wall += e["fem"]["wall_time"]
        out["fem_crosscheck"][load] = row
    out["fem_real_time_factor"] = fem_sim / fem_wall if fem_wall > 0 else None
    out["fem_wall_time"] = fem_wall
    out["total_wall_time"] = wall
    return out


def save_npz(results: dict, summary: dict, path: Path):
    """All marker fields and time series; written to a temporary file and renamed over ``path``."""
    arrays = {"loads": np.array(list(results["loads"].keys())),
              "summary_json": np.array(json_line(summary))}
    for load, e in results["loads"].items():
        arrays[f"{load}_covered"] = e["covered"]
        for model in ("fem", "hydro"):
            if model not in e:
                continue
            r = e[model]
            arrays["rest"] = r["rest"]
            for key in ("markers", "series", "times", "loader_q", "loader_force"):
                arrays[f"{load}_{model}_{key}"] = np.asarray(r[key])
            if model == "fem":
                arrays[f"{load}_fem_vertices"] = r["vertices"]
                arrays["mesh_vertices"] = e["mesh"].vertices
                arrays["mesh_tets"] = e["mesh"].tets
                arrays["mesh_front"] = e["mesh"].front
    with atomic_output(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    resolution = args.resolution or (SMOKE_RESOLUTION if args.smoke else FemParams.resolution)
    T = args.simulation_time or (SMOKE_TIME if args.smoke else 0.5)
    if not T > 0 or not args.time_step > 0:
        print("--simulation_time and --time_step must be > 0", file=sys.stderr)
        return 2
    fem = FemParams(resolution=resolution, youngs_modulus=args.youngs_modulus,
                    poissons_ratio=args.poissons_ratio, time_step=args.time_step)
    lp = LoadParams(press_depth=args.press_depth, normal_force=args.normal_force,
                    shear_force=args.shear_force, torque=args.torque, plate_size=args.plate_size)
    t0 = time.perf_counter()
    try:
        gripper = load_scenario(args.scenario).gripper
        if args.shear_model is not None:
            gripper.gel.shear_model = args.shear_model
        if args.marker_field is not None:
            gripper.gel.marker_field = args.marker_field
        gripper.gel.validate()
    except ValueError as e:
        print(f"fem_crosscheck: {e}", file=sys.stderr)
        return 2
    fem_runs = load_fem_runs(args.fem_from, gripper.gel) if args.fem_from else None
    results = run_crosscheck(args.loads, gripper=gripper, fem=fem, lp=lp,
                             simulation_time=T, samples=3 if args.smoke else 20,
                             log=lambda s: print(s, flush=True), fem_runs=fem_runs)
    wall = time.perf_counter() - t0
    print_table(results)
    summary = json_summary(results, wall)
    save_npz(results, summary, args.out)
    rtf = summary["fem_real_time_factor"]
    print(f"\nFEM real-time factor {rtf:.3g} ({summary['fem_wall_time']:.1f} s wall), "
          f"total {wall:.1f} s; saved {args.out}" if rtf else f"\ntotal {wall:.1f} s; saved {args.out}")
    print(json_line(summary, compact=True))
    failed = any(e["errors"] for e in results["loads"].values())
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
