"""The δ0 slip test (paper §IV-A, Fig. 6) on the FEM pad: press a rigid plate onto the Drake
DeformableModel gel with a normal force N, ramp a tangential force until the plate slides, and
fit δ^M = δ0·ΔN over the contact markers of the trials at several N (issue 21, "δ0 from the
continuum").

Each trial is tacman_drake.studies.fem_slip.run_fem_slip_trial: the FEM pad of
diagrams/fem_crosscheck.py (12×12×3 cells, linear-corotated, E = gel.hydroelastic_modulus,
ν 0.45, 2 ms SAP step), a rigid plate 15 mm along the pull × 24 mm (slip.py's block contact),
normal force ramped over 0.1 s and held 0.05 s, then the tangential force ramped at 30 N/s.
Slip is Drake's Coulomb friction (gel μ combined with the plate's as 2μ₁μ₂/(μ₁+μ₂)); the onset
(plate-vs-gel speed above half the plate's speed), δ^M, ΔN, the contact markers and the fit are
tacman_drake.studies.slip's definitions (fem_slip's module docstring). The result is set beside
the station's pads (docs/studies.md, the slip test at 4–14 N) and the paper's δ0 = 1.5.

A trial whose simulation fails (SAP does not converge) is retried once from a 0.11 mm instead of
0.1 mm initial gap (diagrams/slip_test.py's remedy); both attempts are listed.

Output (--out, JSON lines, rewritten atomically after every trial so a long run leaves what it
finished): one "run" record (parameters, command line), one "trial" record per trial, one "fit"
record per plate μ (slip.py's fit over all contact markers, R², and a fit over the per-trial
means, one point per N). --table writes a Markdown table, --npz every trial's time series.
Prints progress and one table row per trial, then the fits as one JSON line (the last line of
stdout). Exit status 0 if every plate μ has a trial that slipped, 1 otherwise, 2 on bad arguments.

The FEM runs at ≈ 0.007× real time: a trial (0.3–0.6 s simulated) takes 45–90 s on a quiet
machine. --smoke is a tiny version (4×4×1 cells, trials at 4 and 8 N on μ 0.4) for the tests.

Examples:
    python diagrams/fem_slip_test.py --out results/fem_slip.jsonl --table results/fem_slip.md
    python diagrams/fem_slip_test.py --mu 0.4 --normal_forces 4,8,12,16
    python diagrams/fem_slip_test.py --smoke --out /tmp/fem_slip_smoke.jsonl
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from tacman_drake.catalog import load_scenario
from tacman_drake.io import atomic_output, json_line
from tacman_drake.studies.fem import FemParams, resolution_arg
from tacman_drake.studies.fem_slip import (
    PAPER_DELTA0,
    FemSlipParams,
    FemSlipTrial,
    fit_trials,
    run_fem_slip_trial,
)
from tacman_drake.studies.slip import combine_mu

SMOKE_RESOLUTION = (4, 4, 1)
SMOKE_FORCES = (4.0, 8.0)
SMOKE_MU = (0.4,)
# Initial plate-to-gel gap of each attempt, m (a retry closes from a little further).
GAPS = (0.1e-3, 0.11e-3)
# The station's pads in the same test (docs/studies.md, "The δ0 slip test": 4–14 N, 6 trials,
# fit over all contact markers), by block μ.
STATION_DELTA0 = {0.4: {"rigid": 1.849, "distributed": 1.218},
                  0.8: {"rigid": 2.789, "distributed": 1.929}}


def parse_list(name: str, lo_ok: bool):
    def parse(text: str) -> list[float]:
        try:
            values = [float(x) for x in text.split(",") if x.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"--{name}: expected comma-separated numbers, got {text!r}")
        bad = [v for v in values if not math.isfinite(v) or v < 0 or (v == 0 and not lo_ok)]
        if not values or bad:
            kind = "numbers >= 0" if lo_ok else "positive numbers"
            raise argparse.ArgumentTypeError(f"--{name}: expected {kind}, got {text!r}")
        return values
    return parse


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mu", type=parse_list("mu", True), default=None,
                        help="plate (block) friction coefficients, comma-separated (default 0.4,0.8: "
                             "slip.py's block and the handle; 0.4 with --smoke)")
    parser.add_argument("--normal_forces", type=parse_list("normal_forces", False), default=None,
                        help="normal forces, N, comma-separated (default 4,8,12; 4,8 with --smoke)")
    parser.add_argument("--out", type=Path, default=Path("results/fem_slip.jsonl"),
                        help="JSON-lines output (default results/fem_slip.jsonl)")
    parser.add_argument("--table", type=Path, default=None, help="also write a Markdown table here")
    parser.add_argument("--table_from", type=Path, default=None,
                        help="simulate nothing: write --table (default: stdout) from this earlier --out")
    parser.add_argument("--npz", type=Path, default=None, help="also save every trial's time series here")
    parser.add_argument("--resolution", type=resolution_arg, default=None,
                        help="FEM cells along S y, S z, S x (default 12x12x3; 4x4x1 with --smoke)")
    parser.add_argument("--time_step", type=positive, default=None, help="plant step, s (default 0.002)")
    parser.add_argument("--youngs_modulus", type=positive, default=None,
                        help="FEM Young's modulus, Pa (default the gel's hydroelastic modulus)")
    parser.add_argument("--pull_rate", type=positive, default=30.0,
                        help="tangential force ramp, N/s (default 30)")
    parser.add_argument("--onset_speed", type=positive, default=None,
                        help="a fixed onset threshold on the plate-vs-gel speed, m/s (default: half the "
                             "plate's own speed, slip.py's half the pull speed)")
    parser.add_argument("--simulation_time", type=positive, default=None,
                        help="cap on simulated time per trial, s (default 1.0; 0.6 with --smoke)")
    parser.add_argument("--scenario", default="drawer",
                        help="built-in scenario or YAML path whose gel is meshed (default drawer)")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny run for the tests: 4x4x1 cells, trials at 4 and 8 N on μ 0.4")
    parser.add_argument("--quiet", action="store_true", help="print only the JSON line")
    return parser


def trial_record(tr: FemSlipTrial, attempts: list) -> dict:
    s = tr.summary()
    rec = {"kind": "trial", "plate_mu": tr.plate_mu, "gel_mu": tr.gel_mu,
           "mu_combined": round(tr.mu_combined, 4), "normal_force": tr.normal_force,
           "slipped": tr.slipped, "attempts": attempts,
           "resolution": s["resolution"], "time_step": tr.time_step,
           "youngs_modulus": tr.youngs_modulus, "pull_rate": tr.pull_rate,
           "simulated_time_s": round(s["simulated_time"], 4), "wall_time_s": round(tr.wall_time, 2)}
    if tr.slipped:
        rec.update({
            "ratio": round(s["ratio"], 4), "ratio_of_max": round(s["ratio_of_max"], 4),
            "n_markers": s["n_markers"],
            "dN_mean_mm": round(s["dN_mean"] * 1e3, 4), "dM_mean_mm": round(s["dM_mean"] * 1e3, 4),
            "dN_max_mm": round(s["dN_max"] * 1e3, 4), "dM_max_mm": round(s["dM_max"] * 1e3, 4),
            "onset_time_s": round(s["onset_time"], 4),
            "contact_normal_force_N": round(s["contact_normal_force"], 4),
            "contact_friction_force_N": round(s["contact_friction_force"], 4),
            "friction_over_normal": round(s["friction_over_normal"], 4),
            "applied_force_at_onset_N": round(s["applied_force_at_onset"], 4),
            "max_stuck_speed_mm_s": round(s["max_stuck_speed"] * 1e3, 4),
            "max_stuck_slip_mm": round(s["max_stuck_slip"] * 1e3, 4),
            "slip_after_mm": round(s["slip_after"] * 1e3, 4),
            "slip_at_onset_mm": round(s["slip_at_onset"] * 1e3, 4),
            "plate_speed_at_onset_mm_s": round(s["plate_speed_at_onset"] * 1e3, 4),
            "rel_speed_at_onset_mm_s": round(s["rel_speed_at_onset"] * 1e3, 4),
            "delta0_hydro_predicted": round(s["delta0_hydro_predicted"], 4),
        })
        if "ratio_full_friction" in s:
            rec.update({"ratio_full_friction": round(s["ratio_full_friction"], 4),
                        "full_friction_time_s": round(s["full_friction_time"], 4),
                        "n_markers_full": s["n_markers_full"],
                        "dN_mean_full_mm": round(s["dN_mean_full"] * 1e3, 4),
                        "dM_mean_full_mm": round(s["dM_mean_full"] * 1e3, 4),
                        "slip_at_full_friction_mm": round(s["slip_at_full_friction"] * 1e3, 4)})
    return rec


def fit_record(mu: float, gel_mu: float, trials: list) -> dict:
    rec = {"kind": "fit", "plate_mu": mu, "mu_combined": round(combine_mu(gel_mu, mu), 4),
           "paper_delta0": PAPER_DELTA0, "station": STATION_DELTA0.get(mu)}
    try:
        fit = fit_trials(trials)
    except ValueError as e:
        rec["error"] = str(e)
        return rec
    rec.update({"delta0_fit": round(fit["delta0"], 4), "r2": round(fit["r2"], 4),
                "n_points": fit["n_points"], "n_trials": fit["n_trials"],
                "normal_forces": fit["normal_forces"], "ratios": [round(r, 4) for r in fit["ratios"]],
                "delta0_fit_of_means": round(fit["delta0_means"], 4),
                "r2_of_means": round(fit["r2_means"], 4),
                "paper_delta0_is_lower_bound": bool(fit["delta0"] > PAPER_DELTA0)})
    try:
        full = fit_trials(trials, at="full_friction")
        rec["full_friction"] = {"delta0_fit": round(full["delta0"], 4), "r2": round(full["r2"], 4),
                                "n_points": full["n_points"], "normal_forces": full["normal_forces"],
                                "ratios": [round(r, 4) for r in full["ratios"]],
                                "delta0_fit_of_means": round(full["delta0_means"], 4),
                                "r2_of_means": round(full["r2_means"], 4)}
    except ValueError as e:
        rec["full_friction"] = {"error": str(e)}
    return rec


def markdown(records: list, source: str = "") -> str:
    """The table of a run's records; ``source``: the records' file name, named in the title (so
    tests/test_committed_tables.py can regenerate a committed table from its records)."""
    trials = [r for r in records if r["kind"] == "trial"]
    fits = [r for r in records if r["kind"] == "fit"]
    run = records[0] if records and records[0]["kind"] == "run" else {}
    res = "×".join(str(x) for x in run.get("resolution", [])) or "?"
    nan = float("nan")
    origin = f": from {source}" if source else ""
    lines = [f"### δ0 slip test on the FEM pad{origin} (diagrams/fem_slip_test.py; {res} cells, "
             f"{run.get('time_step', nan) * 1e3:g} ms, E {run.get('youngs_modulus', nan):g} Pa, "
             f"ν {run.get('poissons_ratio', nan):g}, pull {run.get('pull_rate', nan):g} N/s)", "",
             "ΔS/ΔN at slip = mean δ^M / mean ΔN over the contact markers at the last held sample "
             f"before onset (slip.py's readout; onset: {run.get('onset_rule', '?')}); "
             "\"at full friction\" reads it where F_t first reaches 0.95·μ·F_n.", "",
             "Made with `python diagrams/fem_slip_test.py " + " ".join(run.get("argv", [])) + "`"
             + (f" ({run['wall_time_s']:.0f} s wall)." if "wall_time_s" in run else "."), "",
             "| block μ | combined μ | N (N) | markers | ΔN mean (mm) | δ^M mean (mm) | ΔS/ΔN at slip "
             "| max δ^M / max ΔN | F_t/F_n at onset | onset after pull (s) | ΔS/ΔN at full friction "
             "| full friction after pull (s) | wall (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in trials:
        if not r["slipped"]:
            lines.append(f"| {r['plate_mu']:g} | {r.get('mu_combined', nan):.3f} | {r['normal_force']:g} "
                         f"| — | — | — | no slip | — | — | — | — | — | {r.get('wall_time_s', nan):.0f} |")
            continue
        full = (f"{r['ratio_full_friction']:.3f} | {r['full_friction_time_s']:.3f}"
                if "ratio_full_friction" in r else "— | —")
        lines.append(f"| {r['plate_mu']:g} | {r['mu_combined']:.3f} | {r['normal_force']:g} "
                     f"| {r['n_markers']} | {r['dN_mean_mm']:.4f} | {r['dM_mean_mm']:.4f} "
                     f"| **{r['ratio']:.3f}** "
                     f"| {r['ratio_of_max']:.3f} | {r['friction_over_normal']:.3f} | {r['onset_time_s']:.3f} "
                     f"| {full} | {r['wall_time_s']:.0f} |")
    lines += ["", "| block μ | FEM δ0 fit, all markers (R²) | fit of per-N means (R²) "
              "| at full friction: all markers (R²) | rigid pad | distributed pad | paper |",
              "|---|---|---|---|---|---|---|"]
    for r in fits:
        st = r.get("station") or {}
        ref = (f"{st['rigid']:.3f} | {st['distributed']:.3f}" if st else "— | —")
        if "delta0_fit" not in r:
            lines.append(f"| {r['plate_mu']:g} | {r.get('error', '—')} | | | {ref} | {PAPER_DELTA0} |")
            continue
        ff = r.get("full_friction", {})
        ffs = f"{ff['delta0_fit']:.3f} ({ff['r2']:.3f})" if "delta0_fit" in ff else "—"
        lines.append(f"| {r['plate_mu']:g} | **{r['delta0_fit']:.3f}** ({r['r2']:.3f}) "
                     f"| {r['delta0_fit_of_means']:.3f} ({r['r2_of_means']:.3f}) | {ffs} | {ref} "
                     f"| {PAPER_DELTA0} |")
    return "\n".join(lines) + "\n"


def write_jsonl(path: Path, records: list) -> None:
    with atomic_output(path) as tmp:
        tmp.write_text("".join(json_line(r) + "\n" for r in records))


def main(argv=None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    if args.table_from is not None:
        try:
            records = [json.loads(line) for line in args.table_from.read_text().splitlines() if line.strip()]
        except (OSError, ValueError) as e:
            parser.error(f"--table_from {args.table_from}: {e}")
        text = markdown(records, args.table_from.name)
        if args.table is None:
            print(text, end="")
        else:
            with atomic_output(args.table) as tmp:
                tmp.write_text(text)
        return 0
    mus = args.mu if args.mu is not None else list(SMOKE_MU if args.smoke else (0.4, 0.8))
    forces = args.normal_forces if args.normal_forces is not None else list(
        SMOKE_FORCES if args.smoke else (4.0, 8.0, 12.0))
    resolution = args.resolution or (SMOKE_RESOLUTION if args.smoke else FemParams().resolution)
    sim_time = args.simulation_time or (0.6 if args.smoke else 1.0)
    try:
        gel = load_scenario(args.scenario).gel
    except ValueError as e:
        parser.error(str(e))
    fem = FemParams(resolution=tuple(resolution), youngs_modulus=args.youngs_modulus)
    if args.time_step is not None:
        fem.time_step = args.time_step
    try:  # every parameter checked before the first (long) simulation
        for mu in mus:
            for force in forces:
                FemSlipParams(normal_force=force, plate_mu=mu, gel=gel, fem=fem, pull_rate=args.pull_rate,
                              simulation_time=sim_time, onset_speed=args.onset_speed).validate()
    except ValueError as e:
        parser.error(str(e))

    say = (lambda *a, **k: None) if args.quiet else (lambda *a, **k: print(*a, **k, flush=True))
    say(f"FEM δ0 slip test: plate μ {mus} on gel μ {gel.mu}, N {forces} N, mesh "
        f"{'x'.join(map(str, resolution))}, E {fem.modulus(gel):g} Pa, step {fem.time_step * 1e3:g} ms, "
        f"pull {args.pull_rate:g} N/s")
    wall0 = time.perf_counter()
    records = [{"kind": "run", "argv": sys.argv[1:] if argv is None else list(argv), "plate_mu": mus,
                "normal_forces": forces, "resolution": list(resolution), "time_step": fem.time_step,
                "youngs_modulus": fem.modulus(gel), "poissons_ratio": fem.poissons_ratio,
                "pull_rate": args.pull_rate, "simulation_time": sim_time, "scenario": args.scenario,
                "onset_rule": ("relative speed > ½ × the plate's speed (min 0.2 mm/s)"
                               if args.onset_speed is None
                               else f"relative speed > {args.onset_speed * 1e3:g} mm/s"),
                "gel_mu": gel.mu, "paper_delta0": PAPER_DELTA0}]
    arrays, fits, all_ok = {}, [], True
    for mu in mus:
        trials = []
        for force in forces:
            trial, attempts = None, []
            for attempt, gap in enumerate(GAPS):
                say(f"μ {mu:g}, N {force:g} N: running (initial gap {gap * 1e3:g} mm)")
                try:
                    trial = run_fem_slip_trial(
                        FemSlipParams(normal_force=force, plate_mu=mu, gel=gel, fem=fem, gap=gap,
                                      pull_rate=args.pull_rate, simulation_time=sim_time,
                                      onset_speed=args.onset_speed),
                        log=None if args.quiet else say)
                    attempts.append({"gap_mm": gap * 1e3, "error": None})
                    break
                except RuntimeError as e:  # SAP failed to converge
                    error = str(e).split(". Reasons")[0]
                    attempts.append({"gap_mm": gap * 1e3, "error": error})
                    say(f"  failed: {error}" + ("; retrying" if attempt + 1 < len(GAPS) else ""))
            if trial is None:
                records.append({"kind": "trial", "plate_mu": mu, "normal_force": force, "slipped": False,
                                "attempts": attempts, "error": attempts[-1]["error"]})
                write_jsonl(args.out, records)
                continue
            trials.append(trial)
            rec = trial_record(trial, attempts)
            records.append(rec)
            arrays.update(trial.to_arrays(f"mu{mu:g}_N{force:g}_"))
            write_jsonl(args.out, records)
            if trial.slipped:
                say(f"  μ {mu:g} N {force:5.1f}: {rec['n_markers']} markers, ΔN {rec['dN_mean_mm']:.4f} mm, "
                    f"δM {rec['dM_mean_mm']:.4f} mm, ΔS/ΔN {rec['ratio']:.3f} "
                    f"(at full friction {rec.get('ratio_full_friction', float('nan')):.3f}), "
                    f"F_t/F_n {rec['friction_over_normal']:.3f} (μ {trial.mu_combined:.3f}), "
                    f"onset {rec['onset_time_s']:.3f} s after the pull, "
                    f"wall {trial.wall_time:.0f} s")
            else:
                say(f"  μ {mu:g} N {force:5.1f}: no slip before t = {trial.t[-1]:.2f} s")
        fit = fit_record(mu, gel.mu, trials)
        fits.append(fit)
        records.append(fit)
        all_ok &= "delta0_fit" in fit
        if "delta0_fit" in fit:
            st = fit["station"] or {}
            say(f"μ {mu:g}: FEM δ0 = {fit['delta0_fit']:.3f} (R² {fit['r2']:.4f}, {fit['n_points']} markers "
                f"of {fit['n_trials']} trials; per-N means {fit['delta0_fit_of_means']:.3f}, "
                f"R² {fit['r2_of_means']:.4f}); rigid pad {st.get('rigid', '—')}, "
                f"distributed {st.get('distributed', '—')}, paper {PAPER_DELTA0}")
        write_jsonl(args.out, records)
    records[0]["wall_time_s"] = round(time.perf_counter() - wall0, 1)
    write_jsonl(args.out, records)
    say(f"wrote {args.out}")
    if args.table is not None:
        with atomic_output(args.table) as tmp:
            tmp.write_text(markdown(records, Path(args.out).name))
        say(f"wrote {args.table}")
    if args.npz is not None:
        with atomic_output(args.npz) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        say(f"wrote {args.npz}")
    print(json_line({"fits": fits, "wall_time_s": records[0]["wall_time_s"]}))
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
