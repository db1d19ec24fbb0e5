"""Draw the δ0 slip test (.npz from diagrams/slip_test.py) like the paper's Fig. 6 (b, c).

Reads the saved trials only (never re-simulates) and draws two panels:

(b) Shear ΔS vs time since the pull started, for three representative trials of the first file
    (lowest, middle and highest grasp force): the mean over the contact markers (line) and the
    range over all of them (band), the slip onset (dotted vertical line, from ground truth) and
    δ^M, the peak shear up to onset, i.e. while the block is still held (dot). The block's
    ground-truth slip on the pad is drawn thin and dashed in the same colour: it stays at zero
    until onset.
(c) δ^M vs ΔN (mm) for every contact marker of every trial, one marker shape per file and one
    colour per grasp force; per file the least-squares line through the origin (solid, with δ0
    and R²) and the physics' prediction μ·E·A/(H·k_s) (dashed); the paper's δ0 = 1.5 (dotted).

Usage:  python analysis/plot_slip.py results/slip.npz [results/slip_handle.npz …] -o slip.png
        [--dpi 100]

Exit status 0 on success; a missing file or a file that is not a slip-test result (the missing
keys are named) stops with a message and exit status 1.
"""

import argparse
import io
import json
import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # before pyplot: never needs a display
import matplotlib.pyplot as plt
from tacman_drake.io import write_bytes_atomic  # noqa: E402

PAPER_DELTA0 = 1.5  # tacman_drake.studies.slip.PAPER_DELTA0 (kept literal: this script needs no pydrake)
TRIAL_KEYS = ("grasp_force", "t", "t_pull", "dN", "dS", "slip", "onset_index", "contact", "time_step",
              "sensor_period", "mu_combined", "delta0_predicted")
MARKERS = ("o", "s", "^", "D", "v")


class SlipLogError(ValueError):
    pass


def load(path: Path) -> dict:
    """{meta, dN, dM, which, trials: [dict per trial]} from one slip-test .npz."""
    if not path.exists():
        raise SlipLogError(f"{path}: no such file")
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:  # not a zip / not an npz
        raise SlipLogError(f"{path}: not an .npz file ({e})") from None
    with data:
        missing = [k for k in ("meta", "n_trials") if k not in data.files]
        if missing:
            raise SlipLogError(f"{path}: not a slip-test result, missing keys: {', '.join(missing)}")
        meta = json.loads(str(data["meta"]))
        n = int(data["n_trials"])
        if n == 0:
            raise SlipLogError(f"{path}: no trial slipped, nothing to plot")
        missing = [k for k in ("dN_all", "dM_all", "trial_of_point") if k not in data.files]
        missing += [f"trial{i}_{k}" for i in range(n) for k in TRIAL_KEYS
                    if f"trial{i}_{k}" not in data.files]
        if missing:
            raise SlipLogError(f"{path}: not a slip-test result, missing keys: {', '.join(missing[:6])}"
                               + (" …" if len(missing) > 6 else ""))
        trials = []
        for i in range(n):
            tr = {k: data[f"trial{i}_{k}"] for k in TRIAL_KEYS}
            for k in ("grasp_force", "t_pull", "time_step", "sensor_period", "mu_combined",
                      "delta0_predicted"):
                tr[k] = float(tr[k])
            tr["onset_index"] = int(tr["onset_index"])
            trials.append(tr)
        return {"meta": meta, "dN": data["dN_all"], "dM": data["dM_all"],
                "which": data["trial_of_point"], "trials": trials, "path": path}


def _peak_index(tr: dict, pull_index: int) -> int:
    """Same rule as tacman_drake.studies.slip.SlipTrial.peak_index: the last sample showing the block held."""
    lag = 0 if tr["sensor_period"] <= tr["time_step"] * (1 + 1e-9) else 1
    return max(pull_index, min(tr["onset_index"] - 1 + lag, len(tr["t"]) - 1))


def representative(trials: list, k: int = 3) -> list:
    """Indices of the lowest, middle and highest grasp force (fewer if there are fewer trials)."""
    order = sorted(range(len(trials)), key=lambda i: trials[i]["grasp_force"])
    if len(order) <= k:
        return order
    picks = [order[0], order[len(order) // 2], order[-1]]
    return sorted(set(picks), key=picks.index)


def draw(results: list, dpi: int = 100):
    fig, (ax_b, ax_c) = plt.subplots(1, 2, figsize=(11.5, 4.6), gridspec_kw={"width_ratios": [1.1, 1]})
    first = results[0]
    forces = sorted({tr["grasp_force"] for r in results for tr in r["trials"]})
    cmap = plt.get_cmap("viridis")
    colour = {f: cmap(0.05 + 0.85 * (i / max(len(forces) - 1, 1))) for i, f in enumerate(forces)}

    # (b) ΔS vs time, three trials of the first file.
    t_max = 0.0
    for i in representative(first["trials"]):
        tr = first["trials"][i]
        c = colour[tr["grasp_force"]]
        t = tr["t"] - tr["t_pull"]
        keep = t >= -0.02
        contact = tr["contact"].astype(bool)
        dS = tr["dS"][:, contact] * 1e3  # (T, k) over both pads' contact markers, mm
        mean = dS.mean(axis=1)
        k0 = int(np.searchsorted(tr["t"], tr["t_pull"] - 1e-9))
        ip = _peak_index(tr, k0)
        i_peak = k0 + int(np.argmax(mean[k0 : ip + 1]))
        dN_on = float(tr["dN"][ip][contact].mean()) * 1e3
        ax_b.fill_between(t[keep], dS.min(axis=1)[keep], dS.max(axis=1)[keep], color=c, alpha=0.25, lw=0)
        ax_b.plot(t[keep], mean[keep], color=c, lw=1.8,
                  label=f"{tr['grasp_force']:g} N: ΔN = {dN_on:.2f} mm, δ$^M$ = {mean[i_peak]:.2f} mm")
        ax_b.plot(t[keep], np.abs(tr["slip"]).max(axis=1)[keep] * 1e3, color=c, lw=0.9, ls="--")
        t_on = t[tr["onset_index"]]
        ax_b.axvline(t_on, color=c, lw=0.9, ls=":")
        ax_b.plot([t[i_peak]], [mean[i_peak]], "o", color=c, mec="k", mew=0.6, ms=6, zorder=5)
        t_max = max(t_max, float(t[keep][-1]))
    ax_b.plot([], [], "k--", lw=0.9, label="block slip on the pad (ground truth)")
    ax_b.plot([], [], "k:", lw=0.9, label="slip onset")
    ax_b.plot([], [], "o", color="w", mec="k", label="δ$^M$: peak ΔS while the block is held")
    ax_b.set_xlim(-0.02, t_max)
    ax_b.set_ylim(bottom=0)
    ax_b.set_xlabel("time since the pull started (s)")
    ax_b.set_ylabel("shear ΔS of the contact markers (mm)")
    mu_b = first["trials"][0]["mu_combined"]
    ax_b.set_title(f"(b) three trials, block μ {first['meta']['block_mu']:g} (combined μ {mu_b:.2f})",
                   fontsize=10)
    ax_b.legend(fontsize=7.5, loc="upper left", framealpha=0.9)
    ax_b.grid(alpha=0.3)

    # (c) δ^M vs ΔN over all markers/trials, per file.
    x_max = max(float(r["dN"].max()) for r in results) * 1e3 * 1.08
    xs = np.array([0.0, x_max])
    for j, r in enumerate(results):
        meta = r["meta"]
        shape = MARKERS[j % len(MARKERS)]
        for i, tr in enumerate(r["trials"]):
            sel = r["which"] == i
            ax_c.scatter(r["dN"][sel] * 1e3, r["dM"][sel] * 1e3, s=14, marker=shape,
                         color=colour[tr["grasp_force"]], edgecolors="k", linewidths=0.3, alpha=0.8, zorder=3)
        mu_c = r["trials"][0]["mu_combined"]
        ax_c.scatter([], [], s=18, marker=shape, color="0.6", edgecolors="k", linewidths=0.4,
                     label=f"block μ {meta['block_mu']:g} on gel μ {meta['gel_mu']:g}: combined μ {mu_c:.2f}")
        ax_c.plot(xs, meta["delta0_fit"] * xs, color=f"C{3 + j}", lw=1.6,
                  label=f"fit δ0 = {meta['delta0_fit']:.2f}, R² = {meta['r2']:.3f}")
        ax_c.plot(xs, meta["delta0_predicted"] * xs, color=f"C{3 + j}", lw=1.1, ls="--",
                  label=f"predicted μEA/(Hk$_s$) = {meta['delta0_predicted']:.2f}")
    ax_c.plot(xs, PAPER_DELTA0 * xs, "k:", lw=1.3, label=f"paper δ0 = {PAPER_DELTA0:g}")
    for f in forces:
        ax_c.scatter([], [], s=14, color=colour[f], edgecolors="k", linewidths=0.3, label=f"{f:g} N")
    ax_c.set_xlim(0, x_max)
    ax_c.set_ylim(0, None)
    ax_c.set_xlabel("ΔN at onset (mm)")
    ax_c.set_ylabel("δ$^M$ (mm)")
    n_pts = sum(int(r["dN"].size) for r in results)
    ax_c.set_title(f"(c) δ$^M$ vs ΔN: {n_pts} contact markers, line through the origin", fontsize=10)
    handles, labels = ax_c.get_legend_handles_labels()
    n_lines = 3 * len(results) + 1
    leg1 = ax_c.legend(handles[:n_lines], labels[:n_lines], fontsize=7.5, loc="upper left", framealpha=0.9)
    ax_c.add_artist(leg1)
    ax_c.legend(handles[n_lines:], labels[n_lines:], fontsize=7, loc="lower right", title="grasp force",
                title_fontsize=7, ncol=2, framealpha=0.9)
    ax_c.grid(alpha=0.3)
    fig.suptitle("δ0 slip test (Fig. 6): a block squeezed by the gel pads, pulled at "
                 f"{first['meta']['pull_speed'] * 1e3:g} mm/s until Drake's friction lets go", fontsize=11)
    fig.tight_layout()
    return fig


def save_png_atomic(fig, path: Path, dpi: int) -> int:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    data = buf.getvalue()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, data)
    return len(data)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, nargs="+", help="slip-test .npz file(s)")
    parser.add_argument("-o", "--out", type=Path, required=True, help="output .png")
    parser.add_argument("--dpi", type=int, default=100)
    args = parser.parse_args(argv)
    try:
        results = [load(p) for p in args.results]
    except SlipLogError as e:
        print(f"plot_slip: {e}", file=sys.stderr)
        return 1
    fig = draw(results, args.dpi)
    size = save_png_atomic(fig, args.out, args.dpi)
    plt.close(fig)
    print(f"wrote {args.out} ({size / 1024:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
