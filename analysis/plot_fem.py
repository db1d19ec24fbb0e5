"""Draw an FEM cross-check (.npz from diagrams/fem_crosscheck.py) as one PNG, never re-simulating.

One row per load (press, shear, twist, as present in the file), four panels per row:

1. FEM pad, 2. hydroelastic pad: the 7 × 7 markers in the sensor frame S (y right, z up, mm).
   Hollow circles = rest positions; filled dots = rest + scale·ΔS (the tangential displacement,
   exaggerated by the row's ``scale``, the same for both models; arrows from rest to dot),
   coloured by ΔN (mm, shared colour range in the row; the FEM front face can bulge out, ΔN < 0).
   The pad outline and the loader's contact face (dashed) are drawn.
3. ΔN per marker, FEM vs hydroelastic (mm), with the y = x line.
4. ΔS per marker, FEM vs hydroelastic (µm): the y and z components, with the y = x line.

The row title gives the Kabsch transform (rest → loaded, all markers) of both models.

Usage:  python analysis/plot_fem.py results/fem.npz -o fem.png [--dpi 90]

Exit status 0 on success; a missing file or a file that is not an FEM cross-check (the missing
keys are named) stop with a message and exit status 1.
"""

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402
from tacman_drake.io import save_png_atomic  # noqa: E402

MODELS = (("fem", "FEM"), ("hydro", "hydroelastic"))


def load_results(path: Path) -> dict:
    """The npz as a dict of arrays plus the parsed summary; raises ValueError when it is not a
    cross-check file."""
    with np.load(path, allow_pickle=False) as data:
        d = {k: data[k] for k in data.files}
    missing = [k for k in ("loads", "rest", "summary_json") if k not in d]
    if missing:
        raise ValueError(f"{path} is not an FEM cross-check file (missing {', '.join(missing)})")
    loads = [str(x) for x in np.atleast_1d(d["loads"])]
    for load in loads:
        for model, _ in MODELS:
            if f"{load}_{model}_markers" not in d:
                missing.append(f"{load}_{model}_markers")
    if missing:
        raise ValueError(f"{path}: missing {', '.join(missing)}")
    d["loads"] = loads
    d["summary"] = json.loads(str(d["summary_json"]))
    return d


def _loader_rect(load: str, params: dict):
    """(y0, z0, width, height) of the loader's contact face on the pad, mm."""
    g, lp = params["gel"], params["loads"]
    w, length = 1e3 * g["width"], 1e3 * g["length"]
    if load == "press":
        z0 = 1e3 * lp["press_edge"]
        return (-w / 2, z0, w, length / 2 - z0)
    a = 1e3 * lp["plate_size"]
    return (-a / 2, -a / 2, a, a)


def draw(d: dict, dpi: float = 90):
    loads = d["loads"]
    params = d["summary"]["params"]
    summ = d["summary"]["fem_crosscheck"]
    rest = d["rest"]
    g = params["gel"]
    fig, axes = plt.subplots(len(loads), 4, figsize=(16, 4.3 * len(loads)), squeeze=False,
                             layout="constrained",
                             gridspec_kw={"width_ratios": [1, 1, 0.8, 0.8]})
    for row, load in enumerate(loads):
        m = {model: d[f"{load}_{model}_markers"] for model, _ in MODELS}
        dN = {k: v[:, 0] - rest[:, 0] for k, v in m.items()}
        dS = {k: v[:, 1:] - rest[:, 1:] for k, v in m.items()}
        smax = max(np.linalg.norm(v, axis=1).max() for v in dS.values())
        scale = 2.0e-3 / smax if smax > 0 else 1.0  # longest arrow 2 mm on a 3 mm grid
        lo = min(0.0, min(v.min() for v in dN.values())) * 1e3
        hi = max(v.max() for v in dN.values()) * 1e3
        hi = hi if hi > lo else lo + 1e-3
        cmap = "coolwarm" if lo < 0 else "viridis"
        if lo < 0:
            lim = max(-lo, hi)
            lo, hi = -lim, lim
        sc = None
        for col, (model, title) in enumerate(MODELS):
            ax = axes[row, col]
            y0, z0 = 1e3 * rest[:, 1], 1e3 * rest[:, 2]
            y1, z1 = y0 + 1e3 * scale * dS[model][:, 0], z0 + 1e3 * scale * dS[model][:, 1]
            ax.add_patch(Rectangle((-1e3 * g["width"] / 2, -1e3 * g["length"] / 2),
                                   1e3 * g["width"], 1e3 * g["length"], fill=False, lw=1.0,
                                   color="0.4"))
            ax.add_patch(Rectangle(_loader_rect(load, params)[:2], *_loader_rect(load, params)[2:],
                                   fill=True, alpha=0.08, lw=1.0, ls="--", color="tab:blue"))
            ax.scatter(y0, z0, s=22, facecolors="none", edgecolors="0.6", lw=0.7)
            ax.quiver(y0, z0, y1 - y0, z1 - z0, angles="xy", scale_units="xy", scale=1.0,
                      width=0.004, color="0.25")
            sc = ax.scatter(y1, z1, c=1e3 * dN[model], cmap=cmap, vmin=lo, vmax=hi, s=30,
                            edgecolors="k", linewidths=0.3, zorder=3)
            s = summ.get(load, {}).get(model, {})
            t = np.asarray(s.get("kabsch_t", [np.nan] * 3)) * 1e3
            ax.set_title(f"{load}: {title}\nKabsch t = ({t[0]:+.3f}, {t[1]:+.3f}, {t[2]:+.3f}) mm,"
                         f" rot {s.get('kabsch_rot_deg', float('nan')):.2f}°", fontsize=8)
            ax.set_aspect("equal")
            ax.set_xlim(-14, 14)
            ax.set_ylim(-14, 14)
            ax.set_xlabel("S y (mm)", fontsize=8)
            ax.set_ylabel("S z (mm)", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.text(0.02, 0.02, f"ΔS ×{scale:.3g}", transform=ax.transAxes, fontsize=7.5,
                    color="0.3")
        cb = fig.colorbar(sc, ax=axes[row, :2].tolist(), shrink=0.9, aspect=25, pad=0.01)
        cb.set_label("ΔN (mm)", fontsize=8)
        cb.ax.tick_params(labelsize=7)
        # ΔN scatter
        ax = axes[row, 2]
        cover = d.get(f"{load}_covered", np.zeros(len(rest), bool)).astype(bool)
        a, b = 1e3 * dN["hydro"], 1e3 * dN["fem"]
        ax.scatter(a[cover], b[cover], s=14, color="tab:blue", label="under loader")
        ax.scatter(a[~cover], b[~cover], s=14, color="tab:orange", label="off loader")
        r = [min(a.min(), b.min(), 0.0), max(a.max(), b.max(), 1e-3)]
        ax.plot(r, r, color="0.5", lw=0.8, ls="--")
        ax.set_xlabel("hydroelastic ΔN (mm)", fontsize=8)
        ax.set_ylabel("FEM ΔN (mm)", fontsize=8)
        ax.set_title(f"{load}: ΔN per marker", fontsize=8.5)
        ax.legend(fontsize=7, loc="upper left")
        ax.tick_params(labelsize=7)
        # ΔS scatter
        ax = axes[row, 3]
        a, b = 1e6 * dS["hydro"], 1e6 * dS["fem"]
        ax.scatter(a[:, 0], b[:, 0], s=14, color="tab:green", label="ΔS_y")
        ax.scatter(a[:, 1], b[:, 1], s=14, color="tab:purple", marker="^", label="ΔS_z")
        r = [min(a.min(), b.min(), 0.0), max(a.max(), b.max(), 1.0)]
        ax.plot(r, r, color="0.5", lw=0.8, ls="--")
        ax.set_xlabel("hydroelastic ΔS (µm)", fontsize=8)
        ax.set_ylabel("FEM ΔS (µm)", fontsize=8)
        ax.set_title(f"{load}: ΔS per marker", fontsize=8.5)
        ax.legend(fontsize=7, loc="upper left")
        ax.tick_params(labelsize=7)
    fem = params["fem"]
    res = "×".join(str(x) for x in fem["resolution"])
    fig.suptitle(f"FEM cross-check of the gel pad: {res} cells, E = "
                 f"{fem['youngs_modulus'] or g['hydroelastic_modulus']:.3g} Pa, ν = "
                 f"{fem['poissons_ratio']} vs hydroelastic E_h = {g['hydroelastic_modulus']:.3g} Pa, "
                 f"k_s = {g['shear_stiffness']:.0f} N/m (tangential displacement exaggerated ×scale)",
                 fontsize=10)
    return fig


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("npz", type=Path)
    parser.add_argument("-o", "--out", type=Path, required=True)
    parser.add_argument("--dpi", type=float, default=90)
    args = parser.parse_args(argv)
    try:
        d = load_results(args.npz)
    except (OSError, ValueError, KeyError) as exc:
        print(f"plot_fem: {exc}", file=sys.stderr)
        return 1
    fig = draw(d, args.dpi)
    save_png_atomic(fig, args.out, args.dpi)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
