"""Figure of the partial-slip study (diagrams/partial_slip.py): (a) stuck fraction of the contact
cells against Q/Q_lim for the ramped force and the ramped torque, with the brush model and
Cattaneo–Mindlin's (c/a)²; (b, c) the load at which each contact cell starts to slip (white: it
never left the friction cone before the run ended).

Usage: python analysis/plot_partial_slip.py results/partial_slip.npz -o docs/figures/partial_slip.png
"""

import argparse
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tacman_drake.gel_field import cattaneo_mindlin_stick_ratio, cell_centres  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("npz")
    parser.add_argument("-o", "--out", default="partial_slip.png")
    args = parser.parse_args(argv)
    d = np.load(args.npz)
    summary = json.loads(str(d["summary_json"]))
    n = int(d["cells"])
    c = cell_centres(0.024, 0.024, n) * 1e3
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    ax = axes[0]
    for load, style in (("shear", "-"), ("twist", "--")):
        q, stuck, touch = d[f"{load}_q"], d[f"{load}_stuck"], d[f"{load}_touching"]
        ramp = d[f"{load}_t"] > float(d[f"{load}_t_ramp"])
        frac = stuck.sum(axis=1) / np.maximum(touch.sum(axis=1), 1)
        ax.plot(q[ramp], frac[ramp], style, color="k",
                label=f"measured, ramped {'force' if load == 'shear' else 'torque'}")
    qs = np.linspace(0, 1, 101)
    ax.plot(qs, cattaneo_mindlin_stick_ratio(qs, 1.0, 1.0) ** 2, color="C0", label="Cattaneo–Mindlin (c/a)²")
    s = summary["shear"]
    ax.plot(s["q"], s["brush"], "o", color="C1", label="brush model (same cells)")
    ax.set_xlabel("Q / Q_lim")
    ax.set_ylabel("stuck fraction of contact cells")
    ax.set_xlim(0, 1.2)
    ax.set_ylim(-0.02, 1.05)
    ax.legend(fontsize=8)
    ax.set_title("(a) stuck area shrinks with load")
    for ax, load in zip(axes[1:], ("shear", "twist")):
        q, stuck, touch, contact = (d[f"{load}_q"], d[f"{load}_stuck"], d[f"{load}_touching"],
                                    d[f"{load}_contact"])
        ramp = d[f"{load}_t"] > float(d[f"{load}_t_ramp"])
        slipping = touch & ~stuck & ramp[:, None]
        first = np.full(len(contact), np.nan)
        for cell in np.nonzero(contact)[0]:
            k = np.nonzero(slipping[:, cell])[0]
            first[cell] = q[k[0]] if len(k) else np.nan
        ax.scatter(c[:, 0], c[:, 1], s=6, color="0.7")
        sc = ax.scatter(c[contact, 0], c[contact, 1], c=first[contact], cmap="viridis", vmin=0.2, vmax=1.1,
                        s=330, marker="s", edgecolors="k")
        never = contact & np.isnan(first)
        ax.scatter(c[never, 0], c[never, 1], s=330, marker="s", facecolors="white", edgecolors="k")
        fig.colorbar(sc, ax=ax, label="Q/Q_lim at which the cell starts to slip")
        ax.set_aspect("equal")
        ax.set_xlabel("S y (mm)")
        ax.set_ylabel("S z (mm)")
        ax.set_title(f"({'b' if load == 'shear' else 'c'}) slip onset per cell, "
                     f"{'force along +y' if load == 'shear' else 'torque about x'}", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
