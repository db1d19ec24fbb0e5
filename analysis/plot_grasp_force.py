"""Grasping-force study (the paper's Fig. 16) from sweep logs: cycles, time and ΔN per grasp force.

Reads one or more JSONL files written by ``tacman-drake sweep SCENARIO --set grasp.force=...``
(one line per episode, with ``cell["grasp.force"]``) and draws, against the grasp force:
execution–recovery cycles to success, simulated time to success, and the gel's normal
deformation at the grasp and at its largest during the run, with the elastic limit e_n and the
controller's α·e_n bound. Failed episodes are drawn as crosses. Also writes a markdown table (beside
the PNG, or at --table) whose title names the records. Never re-simulates.

    python analysis/plot_grasp_force.py docs/results/grasp_force_drawer.jsonl \\
        docs/results/grasp_force_cabinet_left.jsonl -o docs/figures/grasp_force.png \\
        --table docs/results/grasp_force.md
"""

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from tacman_drake.io import atomic_output, write_text_atomic  # noqa: E402

E_N_MM = 2.0  # Table I: normal elastic limit
ALPHA = 0.6  # Table I: safety margin


def load(paths):
    """{scenario: [records sorted by force]}; raises SystemExit naming a bad file or line."""
    runs = {}
    for path in paths:
        path = Path(path)
        if not path.is_file():
            raise SystemExit(f"plot_grasp_force: no such file: {path}")
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                force = float(rec["cell"]["grasp.force"])
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
                raise SystemExit(f"plot_grasp_force: {path}:{n}: not a grasp-force sweep record ({e})")
            rec["_force"] = force
            runs.setdefault(rec["scenario"], {})[force] = rec  # a later line for a cell wins
    if not runs:
        raise SystemExit("plot_grasp_force: no records")
    return {k: [v[f] for f in sorted(v)] for k, v in runs.items()}


TITLE = "Grasping-force study: from "


def table(runs, title=None) -> str:
    """The markdown table, one row per (object, force); with ``title`` a ``### title`` line first
    (the committed table names its records there: ``Grasping-force study: from A.jsonl, B.jsonl``)."""
    head = [f"### {title}", ""] if title else []
    rows = head + ["| object | grasp force (N) | ΔN at grasp (mm) | max ΔN (mm) | success | cycles | "
            "sim time to success (s) | max slip (mm) | termination |",
            "|---|---:|---:|---:|---|---:|---:|---:|---|"]
    for name, recs in runs.items():
        for r in recs:
            ic = r.get("initial_contact") or {}
            t = r.get("time_to_success_s")
            rows.append(f"| {name} | {r['_force']:g} | {ic.get('dN_max_mm', float('nan')):.3f} | "
                        f"{r.get('max_dN_mm', float('nan')):.3f} | {'yes' if r['success'] else 'no'} | "
                        f"{r.get('cycles')} | {'—' if t is None else f'{t:.2f}'} | "
                        f"{r.get('max_slip_mm', float('nan')):.2f} | {r.get('termination')} |")
    return "\n".join(rows) + "\n"


def plot(runs, out: Path, dpi: int):
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for (name, recs), color in zip(runs.items(), colors):
        F = [r["_force"] for r in recs]
        ok = [r["success"] for r in recs]
        cycles = [r.get("cycles") or 0 for r in recs]
        t = [r["time_to_success_s"] if r["success"] else r["sim_time_s"] for r in recs]
        dN0 = [(r.get("initial_contact") or {}).get("dN_max_mm", float("nan")) for r in recs]
        dNmax = [r.get("max_dN_mm", float("nan")) for r in recs]
        for ax, y in ((axes[0], cycles), (axes[1], t)):
            ax.plot(F, y, "-", color=color, alpha=0.5)
            ax.plot([f for f, s in zip(F, ok) if s], [v for v, s in zip(y, ok) if s], "o",
                    color=color, label=f"{name} (success)")
            ax.plot([f for f, s in zip(F, ok) if not s], [v for v, s in zip(y, ok) if not s], "x",
                    color=color, ms=9, mew=2, label=f"{name} (failed)")
        axes[2].plot(F, dN0, "o-", color=color, label=f"{name}: at the grasp")
        axes[2].plot(F, dNmax, "s--", color=color, mfc="none", label=f"{name}: largest in the run")
    axes[0].set_ylabel("execution–recovery cycles to success")
    axes[1].set_ylabel("simulated time to success (s)\n(failed: time the run ended)")
    axes[2].axhline(E_N_MM, color="k", ls="--", lw=1, label="elastic limit e_n")
    axes[2].axhline(ALPHA * E_N_MM, color="tab:red", ls=":", lw=1.5, label="bound α·e_n")
    axes[2].set_ylabel("ΔN (mm)")
    for ax in axes:
        ax.set_xlabel("grasp force per pad (N)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Grasping-force study (cf. Fig. 16): Tac-Man on the drawer and the door")
    with atomic_output(out) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("jsonl", nargs="+", help="sweep logs over grasp.force")
    parser.add_argument("-o", "--out", default="grasp_force.png", help="output PNG")
    parser.add_argument("--table", default=None, metavar="F.md",
                        help="the markdown table (default: beside the PNG); its title names the records")
    parser.add_argument("--dpi", type=int, default=100)
    args = parser.parse_args(argv)
    runs = load(args.jsonl)
    out = Path(args.out)
    plot(runs, out, args.dpi)
    title = TITLE + ", ".join(Path(p).name for p in args.jsonl)
    md = write_text_atomic(Path(args.table) if args.table else out.with_suffix(".md"), table(runs, title))
    print(f"wrote {out} and {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
