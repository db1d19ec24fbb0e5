"""The FEM cross-check's table from its committed .npz files, never re-simulating.

Reads the rigid pad's run (``diagrams/fem_crosscheck.py --out fem.npz``: the FEM pad and the
station's hydroelastic pad under the same three loads) and, optionally, the distributed pad's run
on the same FEM fields (``--shear_model distributed --fem_from fem.npz``), and writes one
markdown table: per load the quantities the README discusses, for the FEM pad, the rigid pad and
the distributed pad, and (last column) the distributed pad's targets from issue 13 with whether
they are met. Everything comes from the marker fields and the summary stored in the files, in the
sensor frame S (x = inward normal; ΔN = p_SM.x, ΔS = |p_SM.yz − rest|).

    python analysis/fem_table.py docs/results/fem.npz docs/results/fem_distributed.npz \\
        --out docs/results/fem.md

The table's title names the files (``FEM cross-check: from fem.npz, fem_distributed.npz``), so
``tests/test_committed_tables.py`` can regenerate it. Exit status 0, or 1 with a message naming
the file when it is missing or not a cross-check.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tacman_drake.io import write_text_atomic

TITLE = "FEM cross-check: from "
LOADS = ("press", "shear", "twist")


def load_run(path) -> dict:
    """``{"summary": parsed summary_json, "rest": (49, 3), load: {"fem"/"hydro": (49, 3) markers,
    "covered": (49,) bool}}`` from one cross-check file; ValueError naming what is missing."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    with np.load(path, allow_pickle=False) as d:
        missing = [k for k in ("summary_json", "rest", "loads") if k not in d.files]
        if missing:
            raise ValueError(f"{path}: not an FEM cross-check (missing {', '.join(missing)})")
        out = {"summary": json.loads(str(d["summary_json"])), "rest": d["rest"], "name": path.name}
        for load in (str(x) for x in d["loads"]):
            keys = [f"{load}_fem_markers", f"{load}_hydro_markers", f"{load}_covered"]
            if all(k in d.files for k in keys):
                out[load] = {"fem": d[keys[0]], "hydro": d[keys[1]], "covered": d[keys[2]].astype(bool)}
    return out


def _fields(run, load, model):
    markers, rest = run[load][model], run["rest"]
    dN = markers[:, 0] - rest[:, 0]
    dS = np.linalg.norm(markers[:, 1:] - rest[:, 1:], axis=1)
    return dN, dS


def metrics(run, load, model) -> dict:
    """The table's quantities for one model (``"fem"`` or ``"hydro"``) under one load (mm, N,
    N/m, N·m/rad, deg); for the hydroelastic pad also the per-marker ΔS RMS against the FEM field
    (``studies.fem.compare``'s ``rms_dS_diff``, stored in the run's summary: a ``--fem_from`` run
    holds the same FEM field as the run it reused)."""
    row = run["summary"]["fem_crosscheck"][load]
    s = row[model]
    rest, cover = run["rest"], run[load]["covered"]
    dN, dS = _fields(run, load, model)
    n = int(round(np.sqrt(len(rest))))
    r, c = np.divmod(np.arange(len(rest)), n)
    ring = (r == 0) | (c == 0) | (r == n - 1) | (c == n - 1)
    half = 0.5 * (n - 1) * np.max(np.abs(np.diff(np.unique(rest[:, 1]))))
    corner = (rest[:, 1] < -0.9 * half) & (np.abs(rest[:, 2]) > 0.9 * half)
    m = {
        "dN_under": 1e3 * dN[cover].mean(), "dN_off_min": 1e3 * dN[~cover].min(),
        "dN_off_mean": 1e3 * dN[~cover].mean(), "dS_max": 1e3 * dS.max(), "dS_mean": 1e3 * dS.mean(),
        "dS_centre": 1e3 * dS[len(rest) // 2], "dS_ring": 1e3 * dS[ring].mean(),
        "dS_corner": 1e3 * dS[corner].mean(),
        "t_all": [1e3 * v for v in s["kabsch_t"]], "t_under": [1e3 * v for v in s["kabsch_covered_t"]],
        "rot_all": s["kabsch_rot_deg"], "rot_under": s["kabsch_covered_rot_deg"],
        "force": s["normal_force"], "depth": 1e3 * s["plate_depth"], "k_n": s.get("k_normal"),
        "k_t": s.get("k_shear"), "k_theta": s.get("k_twist"),
    }
    m["under_read"] = 100.0 * (1.0 - m["t_all"][1] / m["t_under"][1]) if m["t_under"][1] else None
    m["ring_ratio"] = m["rot_all"] / m["rot_under"] if m["rot_under"] else None
    if model != "fem" and "compare" in row:
        m["rms_dS"] = 1e3 * row["compare"]["rms_dS_diff"]
    return m


def _f(v, fmt="{:.3f}"):
    if v is None or not np.isfinite(v):
        return "—"
    text = fmt.format(v)
    return text.lstrip("-") if float(text.rstrip(" %")) == 0.0 else text  # no "-0.000"


def _pair(a, b, fmt="{:.3f}"):
    return f"{_f(a, fmt)} / {_f(b, fmt)}"


def _rel(v, ref):
    return f"{100.0 * (v / ref - 1.0):+.1f} %"


ROWS = {  # load: [(label, cell(m) -> str, target(fem, dist) -> (text, met) or None)]
    "press": [
        ("ΔN under the indenter, mean (mm) / indenter depth (mm)",
         lambda m: _pair(m["dN_under"], m["depth"]), None),
        ("ΔN off the indenter, min / mean (mm)", lambda m: _pair(m["dN_off_min"], m["dN_off_mean"]), None),
        ("ΔS max / mean (mm)", lambda m: _pair(m["dS_max"], m["dS_mean"]), None),
        ("indenter force (N)", lambda m: _f(m["force"], "{:.1f}"), None),
        ("Kabsch t (mm) / rot (deg), all markers",
         lambda m: "(" + ", ".join(_f(v) for v in m["t_all"]) + f") / {_f(m['rot_all'], '{:.2f}')}", None),
        ("per-marker ΔS RMS vs FEM (mm)", lambda m: _f(m.get("rms_dS")), "rms"),
    ],
    "shear": [
        ("ΔN under the plate (mm)", lambda m: _f(m["dN_under"]), None),
        ("ΔS centre (mm)", lambda m: _f(m["dS_centre"]), "dS_centre"),
        ("ΔS edge ring (mm)", lambda m: _f(m["dS_ring"]), "dS_ring"),
        ("ΔS trailing corner (mm)", lambda m: _f(m["dS_corner"]), "dS_corner"),
        ("ΔS max / mean (mm)", lambda m: _pair(m["dS_max"], m["dS_mean"]), None),
        ("Kabsch t_y, all / under the plate (mm)", lambda m: _pair(m["t_all"][1], m["t_under"][1]), None),
        ("Kabsch translation under-read (%)", lambda m: _f(m["under_read"], "{:.1f}"), "under_read"),
        ("k_t = F_t / ΔS under the plate (N/m)", lambda m: _f(m["k_t"], "{:.0f}"), None),
        ("k_n = F_n / ΔN under the plate (kN/m)",
         lambda m: _f(None if m["k_n"] is None else m["k_n"] / 1e3, "{:.1f}"), None),
        ("per-marker ΔS RMS vs FEM (mm)", lambda m: _f(m.get("rms_dS")), "rms"),
    ],
    "twist": [
        ("ΔS centre / edge ring (mm)", lambda m: _pair(m["dS_centre"], m["dS_ring"]), None),
        ("Kabsch rot, all / under the plate (deg)", lambda m: _pair(m["rot_all"], m["rot_under"]), None),
        ("ring-vs-contact ratio (all / under)", lambda m: _f(m["ring_ratio"]), "ring_ratio"),
        ("k_θ = τ / θ under the plate (N·m/rad)", lambda m: _f(m["k_theta"], "{:.2f}"), None),
        ("per-marker ΔS RMS vs FEM (mm)", lambda m: _f(m.get("rms_dS")), "rms"),
    ],
}
TARGETS = {  # issue 13's targets for the distributed pad against the FEM pad
    "dS_centre": "within 20 %", "dS_corner": "within 20 %", "dS_ring": "within 20 %",
    "under_read": "within 5 pp", "ring_ratio": "within 5 pp", "rms": "≤ ½ rigid's",
}


def _target(key, fem, rigid, dist):
    if key in ("dS_centre", "dS_ring", "dS_corner"):
        return f"{_rel(dist[key], fem[key])}, {TARGETS[key]}", abs(dist[key] / fem[key] - 1.0) <= 0.2
    if key == "under_read":
        d = dist[key] - fem[key]
        return f"{d:+.1f} pp, {TARGETS[key]}", abs(d) <= 5.0
    if key == "ring_ratio":
        d = 100.0 * (dist[key] - fem[key])
        return f"{d:+.1f} pp, {TARGETS[key]}", abs(d) <= 5.0
    ratio = dist["rms_dS"] / rigid["rms_dS"]
    return f"{ratio:.2f}× rigid's, {TARGETS[key]}", ratio <= 0.5


def model_name(run) -> str:
    """The pad a run read: ``distributed pad`` (gel.shear_model), ``layer field`` (the rigid pad
    read through gel.marker_field layer) or ``rigid pad``."""
    gel = run["summary"].get("params", {}).get("gel", {})
    if gel.get("shear_model") == "distributed":
        return "distributed pad"
    if gel.get("marker_field") == "layer":
        return "layer field"
    return "rigid pad"


def table(rigid_run, *other_runs, title=None) -> str:
    """The table: the FEM pad and the rigid pad (``rigid_run``), then each of ``other_runs`` (the
    distributed pad's, the layer field's: runs on the same FEM fields) with the targets (issue 13's
    for the distributed pad, the same for every model) and whether they are met."""
    head = [f"### {title}", ""] if title else []
    cols = ["load", "quantity", "FEM", "rigid pad"]
    for k, run in enumerate(other_runs):
        target = "target (issue 13)" if len(other_runs) == 1 else f"{model_name(run)}: target"
        cols += [model_name(run), target, "met"]
    rows = head + ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for load in LOADS:
        if load not in rigid_run:
            continue
        fem = metrics(rigid_run, load, "fem")
        rig = metrics(rigid_run, load, "hydro")
        others = [metrics(run, load, "hydro") if load in run else None for run in other_runs]
        for k, (label, cell, key) in enumerate(ROWS[load]):
            cells = [load if k == 0 else "", label, cell(fem), cell(rig)]
            for other in others:
                cells.append(cell(other) if other else "—")
                if key and other:
                    text, met = _target(key, fem, rig, other)
                    cells += [text, "yes" if met else "**no**"]
                else:
                    cells += ["", ""]
            rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("npz", nargs="+",
                        help="the rigid pad's cross-check, then the other models' on its FEM fields "
                             "(the distributed pad's, the layer field's)")
    parser.add_argument("--out", default=None, metavar="F.md",
                        help="write the table here (default: stdout only)")
    args = parser.parse_args(argv)
    try:
        runs = [load_run(p) for p in args.npz]
    except ValueError as e:
        print(f"fem_table: {e}", file=sys.stderr)
        return 1
    text = table(runs[0], *runs[1:], title=TITLE + ", ".join(Path(p).name for p in args.npz))
    if args.out:
        write_text_atomic(args.out, text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
