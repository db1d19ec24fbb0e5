"""The δ0 slip test (paper §IV-A, Fig. 6): squeeze a slippery block at several grasp forces, pull
it at constant slow speed until it slips, and fit δ^M = δ0·ΔN over every contact marker of every
trial.

Each trial is tacman_drake.studies.slip.run_slip_trial: the station's gripper and gel (3 ms SAP step,
GelSightSensor at the plant step), a rigid-hydroelastic block 15 mm deep along the pull and as
wide as the pad (the drawer bar's contact, A = 15 mm × 24 mm), pulled by a stiff PD at 5 mm/s.
Slip is Drake's Coulomb friction; onset is detected from ground truth (block-vs-pad speed above
half the pull speed). δ^M per marker = its peak shear ΔS up to onset, ΔN its normal deformation
at onset. The fit is compared with the physics' prediction μ·E·A/(H·k_s) (a distributed pad,
gripper.gel.shear_model: the cells' μ·E/G) (μ combined as
2μ1μ2/(μ1+μ2)) and with the paper's δ0 = 1.5.

A trial whose simulation fails (SAP does not converge; it happens at a few forces) is retried
once with a 1.1 mm instead of 1 mm initial gap; both attempts are listed in the JSON
(``sap_failures``), and trials that still fail in ``failures``.

Prints one table row per trial, then one JSON line (the last line of stdout):
delta0_fit, r2, delta0_predicted, n_points, per-trial dN_mean / dM_mean (mm), … .
Saves everything (time series included) to --out (.npz, written atomically) for
analysis/plot_slip.py. Exit status 0 if at least one trial slipped, 1 otherwise, 2 on bad
arguments.

Examples:
    python diagrams/slip_test.py                                   # slippery block, μ 0.4
    python diagrams/slip_test.py --block_mu 0.8 --out results/slip_handle.npz   # handle material
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from tacman_drake.scenario import Scenario
from tacman_drake.catalog import load_scenario
from tacman_drake.studies.slip import PAPER_DELTA0, SlipTrial, SlipTrialParams, fit_delta0, run_slip_trial
from tacman_drake.batch import store
from tacman_drake.evaluation import code_versions
from tacman_drake.io import atomic_output, output_path_problem, json_line

# Initial pad-to-block gap of each attempt, m. SAP fails to converge at a few squeeze forces
# (deterministically, e.g. 7 N and 16 N on μ 0.4 with a 1 mm gap); closing from 1.1 mm instead
# reaches the same settled grasp by a different path and has converged in every case seen.
GAPS = (0.001, 0.0011)


def parse_forces(text: str) -> list[float]:
    try:
        forces = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--forces: expected comma-separated numbers, got {text!r}")
    if not forces or any(not (math.isfinite(f) and f > 0) for f in forces):
        raise argparse.ArgumentTypeError(f"--forces: expected positive numbers, got {text!r}")
    return forces


def positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def save_npz_atomic(path: Path, arrays: dict) -> None:
    """Writes ``arrays`` to ``path`` via a temporary file in the same directory + os.replace."""
    with atomic_output(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--forces", type=parse_forces, default=parse_forces("4,6,8,10,12,14"),
                        help="grasp forces per pad, N, comma-separated (default 4,6,8,10,12,14)")
    parser.add_argument("--block_mu", type=float, default=0.4,
                        help="block friction coefficient (default 0.4: combined with the gel's "
                             "0.8 gives 0.53; 0.8 = the default handle)")
    parser.add_argument("--out", type=Path, default=Path("results/slip.npz"),
                        help="output .npz (default results/slip.npz)")
    parser.add_argument("--simulation_time", type=positive, default=3.0,
                        help="cap on simulated time per trial, s (default 3)")
    parser.add_argument("--time_step", type=positive, default=Scenario().plant_config.time_step,
                        help="plant time step, s (default the station's)")
    parser.add_argument("--pull_speed", type=positive, default=0.005, help="pull speed, m/s (default 0.005)")
    parser.add_argument("--quiet", action="store_true", help="print only the JSON line")
    parser.add_argument("--jsonl", type=Path, default=None,
                        help="also append the JSON line to this file (one whole line, fsynced), with "
                             "the command line and the commit: the committed records of "
                             "docs/results/slip_station.jsonl")
    parser.add_argument("--scenario", default="drawer",
                        help="built-in scenario or YAML path whose gel parameters are tested")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.block_mu) and args.block_mu >= 0):
        parser.error(f"--block_mu must be >= 0, got {args.block_mu}")
    problem = output_path_problem(args.out, args.jsonl)  # a bad output path is said now, not after the run
    if problem:
        parser.error(problem)

    try:
        gel = load_scenario(args.scenario).gel
    except ValueError as e:
        parser.error(str(e))
    say = (lambda *a, **k: None) if args.quiet else (lambda *a, **k: print(*a, **k, flush=True))
    say(f"δ0 slip test: block μ {args.block_mu} on gel μ {gel.mu}, forces {args.forces} N, "
        f"pull {args.pull_speed * 1e3:g} mm/s, time step {args.time_step * 1e3:g} ms")
    say(f"{'F_n':>5} {'N':>3} {'ΔN mm':>7} {'δM mm':>7} {'δM/ΔN':>6} {'pred':>5} {'onset s':>7} "
        f"{'F_n,meas':>8} {'F_t/F_n':>7} {'creep mm/s':>10} {'wall s':>6}")
    wall0 = time.perf_counter()
    trials: list[SlipTrial] = []
    failures, retries = [], []
    for force in args.forces:
        trial = None
        for attempt, gap in enumerate(GAPS):
            try:
                trial = run_slip_trial(SlipTrialParams(
                    grasp_force=force, gel=gel, block_mu=args.block_mu, pull_speed=args.pull_speed,
                    time_step=args.time_step, simulation_time=args.simulation_time, gap=gap))
                break
            except RuntimeError as e:  # SAP failed to converge
                error = str(e).split(". Reasons")[0]
                say(f"{force:5.1f}  {error} (initial gap {gap * 1e3:g} mm)"
                    + ("; retrying" if attempt + 1 < len(GAPS) else ""))
                retries.append({"grasp_force": force, "gap_mm": gap * 1e3, "error": error})
        if trial is None:
            failures.append({"grasp_force": force, "error": error})
            continue
        if not trial.slipped:
            failures.append({"grasp_force": force, "error": f"no slip before t = {trial.t[-1]:.2f} s"})
            say(f"{force:5.1f}  no slip before the time cap ({trial.t[-1]:.2f} s)")
            continue
        trials.append(trial)
        s = trial.summary()
        say(f"{force:5.1f} {s['n_markers']:3d} {s['dN_mean'] * 1e3:7.4f} {s['dM_mean'] * 1e3:7.4f} "
            f"{s['ratio']:6.3f} {trial.delta0_predicted:5.2f} {s['onset_time']:7.3f} "
            f"{s['normal_force']:8.3f} {s['friction_force'] / s['normal_force']:7.4f} "
            f"{s['max_stuck_speed'] * 1e3:10.3f} {s['wall_time']:6.2f}")

    record = {"scenario": args.scenario, "shear_model": gel.shear_model, "marker_field": gel.marker_field,
              "block_mu": args.block_mu, "gel_mu": gel.mu, "forces": args.forces,
              "pull_speed": args.pull_speed, "time_step": args.time_step,
              "paper_delta0": PAPER_DELTA0, "failures": failures, "sap_failures": retries}
    arrays = {}
    if trials:
        dN = np.concatenate([tr.dN_onset for tr in trials])
        dM = np.concatenate([tr.dM for tr in trials])
        which = np.concatenate([np.full(tr.dN_onset.size, k) for k, tr in enumerate(trials)])
        delta0, r2 = fit_delta0(dN, dM)
        predicted = trials[0].delta0_predicted
        record.update({
            "delta0_fit": round(delta0, 4), "r2": round(r2, 4), "delta0_predicted": round(predicted, 4),
            "fit_vs_predicted": round(delta0 / predicted - 1.0, 4), "n_points": int(dN.size),
            "mu_combined": round(trials[0].mu_combined, 4),
            "contact_area_mm2": round(trials[0].contact_area * 1e6, 3),
            "paper_delta0_is_lower_bound": bool(delta0 > PAPER_DELTA0),
            "trials": [{
                "grasp_force": tr.grasp_force,
                "n_markers": int(tr.dN_onset.size),
                "dN_mean_mm": round(float(tr.dN_onset.mean()) * 1e3, 4),
                "dM_mean_mm": round(float(tr.dM.mean()) * 1e3, 4),
                "ratio": round(float(tr.dM.mean() / tr.dN_onset.mean()), 4),
                "onset_time_s": round(tr.onset_time, 4),
                "normal_force_N": round(tr.summary()["normal_force"], 3),
                "friction_over_normal": round(tr.summary()["friction_force"]
                                              / tr.summary()["normal_force"], 4),
                "max_stuck_speed_mm_s": round(tr.max_stuck_speed * 1e3, 4),
            } for tr in trials],
        })
        arrays.update(dN_all=dN, dM_all=dM, trial_of_point=which)
        for k, tr in enumerate(trials):
            arrays.update(tr.to_arrays(f"trial{k}_"))
        say(f"fit δ^M = δ0·ΔN over {dN.size} markers of {len(trials)} trials: δ0 = {delta0:.3f} "
            f"(R² = {r2:.4f}); predicted {'μ·E/G' if gel.distributed else 'μ·E·A/(H·k_s)'} = {predicted:.3f} "
            f"({100 * (delta0 / predicted - 1):+.1f} %); paper δ0 = {PAPER_DELTA0}")
    record["n_trials"] = len(trials)
    record["wall_time_s"] = round(time.perf_counter() - wall0, 2)
    arrays["meta"] = np.array(json_line(record))
    arrays["n_trials"] = np.array(len(trials))
    save_npz_atomic(args.out, arrays)
    say(f"wrote {args.out}")
    print(json_line(record))
    if args.jsonl is not None:
        args.jsonl.parent.mkdir(parents=True, exist_ok=True)
        with open(args.jsonl, "ab") as fh:
            store.append_line(fh, {**record, "argv": list(sys.argv[1:] if argv is None else argv),
                                   **code_versions()})
    return 0 if trials else 1


if __name__ == "__main__":
    sys.exit(main())
