"""Figures of the §IV experiment scripts (diagrams/*_priors.py, diagrams/imperfect_grasp.py).

Every experiment script writes one results folder (results.json, logs/CASE.npz, paths.npz, …;
see :mod:`tacman_drake.batch.experiments`, which runs them). This script draws the figure from
those files only (it never simulates and never imports pydrake), so a figure can be redrawn from a
results folder::

    python analysis/plot_experiment.py results/ambiguous_priors [-o FIG.png]

Exit status: 0, or 1 with a message for a folder that is not an experiment's results.
"""

import argparse
import json
import math
import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import Patch

from tacman_drake.batch.experiments import progress_display
from tacman_drake.episode_log import EpisodeLogError, load_log, runs
from tacman_drake.io import save_png_atomic
from tacman_drake.schema import Stage

EXECUTE, RECOVER = int(Stage.EXECUTE), int(Stage.RECOVER)

EXPERIMENTS = ("ambiguous_priors", "imperfect_priors", "unknown_priors", "obsolescent_priors",
               "imperfect_grasp")
METHOD_COLOUR = {"tacman": "#1f3b73", "servo": "#2a9d8f", "preplanned": "#d1495b"}
SHADE = {"execute": "#cfe0f5", "recover": "#fbc98e", "push": "#b2df8a"}
DPI = 110


# ------------------------------------------------------------------------------------------
# Loading.

def load_results(folder) -> dict:
    """results.json of ``folder`` plus the logs it names; SystemExit with a message otherwise."""
    folder = Path(folder)
    path = folder / "results.json"
    if not path.is_file():
        raise SystemExit(f"error: {folder}: no results.json (not an experiment's results folder)")
    try:
        res = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SystemExit(f"error: {path}: not JSON: {e}")
    if res.get("experiment") not in EXPERIMENTS:
        raise SystemExit(f"error: {path}: unknown experiment {res.get('experiment')!r}")
    res["folder"] = folder
    res["logs"] = {}
    for r in res.get("cases", []):
        log = folder / "logs" / f"{r['case']}.npz"
        if log.is_file() and r.get("termination") != "error":
            try:
                res["logs"][r["case"]] = load_log(log)
            except EpisodeLogError as e:
                raise SystemExit(f"error: {e}") from None
    paths = folder / "paths.npz"
    res["paths"] = dict(np.load(paths)) if paths.is_file() else {}
    return res


# ------------------------------------------------------------------------------------------
# Drawing pieces.

def _units(record):
    revolute = record.get("unit") == "rad"
    return (180 / math.pi, "°") if revolute else (1e3, "mm")


def shade_stages(ax, log):
    """Execute (blue) and recover (orange) spans of a Tac-Man log; nothing for a baseline."""
    t, stage = log["t"], log["stage"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.05
    for code, colour, alpha in ((EXECUTE, SHADE["execute"], 0.6), (RECOVER, SHADE["recover"], 0.7)):
        for i0, i1 in runs(stage == code):
            ax.axvspan(t[i0] - dt / 2, t[i1 - 1] + dt / 2, color=colour, alpha=alpha, lw=0, zorder=0)


def stage_legend():
    return [Patch(color=SHADE["execute"], alpha=0.6, label="execute"),
            Patch(color=SHADE["recover"], alpha=0.7, label="recover")]


def case_colour(record) -> str:
    """Tac-Man blue, the pre-planned baseline red; its control run with the true model grey."""
    if record.get("method") == "preplanned" and str(record.get("case", "")).endswith("_true"):
        return "#7f7f7f"
    if record.get("pushed") is False:  # the obsolescent experiment's control run
        return "#6baed6"
    return METHOD_COLOUR.get(record.get("method"), "k")


def case_label(record) -> str:
    if record.get("pushed") is False:
        method = {"tacman": "Tac-Man", "servo": "Tac-Man servo"}.get(record.get("method"),
                                                                     record.get("method"))
        return f"{method}, no push"
    if record.get("method") == "preplanned":
        scale = record.get("prior_radius_scale")
        if scale is not None:
            return f"pre-planned, prior radius ×{scale:.3g}"
        return "pre-planned"
    return {"tacman": "Tac-Man", "servo": "Tac-Man servo"}.get(record.get("method"),
                                                               str(record.get("method")))


def draw_progress(ax, record, log, *, colour=None, label=None, shade=True, threshold=True):
    k, unit = _units(record)
    if shade and record.get("method") == "tacman":
        shade_stages(ax, log)
    ax.plot(log["t"], k * log["q_object"], color=colour or case_colour(record),
            lw=1.6, label=label or case_label(record))
    if threshold and record.get("target") is not None:
        ax.axhline(k * record["target"], color="#c62828", ls="--", lw=1.0)
    if record.get("time_to_success_s") is not None:
        ax.axvline(record["time_to_success_s"], color="#2e7d32", ls="-.", lw=0.9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"joint position ({unit})")
    ax.grid(alpha=0.3, lw=0.5)


def outcome(record) -> str:
    if record.get("termination") == "error":
        return f"{case_label(record)}: ERROR"
    q = progress_display(record)
    ok = "success" if record.get("success") else "FAILED"
    extra = f", {record['cycles']} cycles" if record.get("cycles") is not None else ""
    tts = record.get("time_to_success_s")
    if tts is None:
        at = ""
    elif record.get("success"):
        at = f" at {tts:.1f} s"
    else:
        at = f" (passed the target at {tts:.1f} s, fell back)"
    return f"{case_label(record)}: {ok}{at}, {q}{extra} ({record.get('termination')})"


def gripper_path(log):
    """(T, 3) measured grasp-frame origin in world, m."""
    return log["X_WG_measured"][:, :3, 3]


def _by_case(res):
    return {r["case"]: r for r in res.get("cases", [])}


def _title(fig, res, text):
    fig.suptitle(f"{text}\n{res.get('command', '')}", fontsize=10)


# ------------------------------------------------------------------------------------------
# Figures, one per experiment.

def figure_ambiguous(res):
    cases = res["cases"]
    n = max(1, len(cases))
    ncol = 2 if n > 1 else 1
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.2 * ncol, 3.3 * nrow), layout="constrained",
                             squeeze=False)
    for ax, r in zip(axes.flat, cases):
        log = res["logs"].get(r["case"])
        if log is None:
            ax.text(0.5, 0.5, f"{r['case']}: no log ({r.get('termination')})", ha="center",
                    transform=ax.transAxes)
            continue
        draw_progress(ax, r, log)
        ax.set_title(f"{r['case']} ({r.get('joint_type')})\n{outcome(r)}", fontsize=9)
    for ax in list(axes.flat)[len(cases):]:
        ax.axis("off")
    axes.flat[0].legend(handles=stage_legend() + [
        plt.Line2D([], [], color=METHOD_COLOUR["tacman"], label="joint position (ground truth)"),
        plt.Line2D([], [], color="#c62828", ls="--", label="success threshold")], fontsize=7,
        loc="upper left")
    _title(fig, res, "Fig. 7 — ambiguous priors: identical fronts, same start grasp and preliminary "
                     "direction, Tac-Man")
    return fig


def _top_view(ax, res, obj, cases):
    P = res["paths"]
    if f"{obj}_true" in P:
        p = P[f"{obj}_true"]
        ax.plot(1e3 * p[:, 1], 1e3 * p[:, 0], color="#2e7d32", lw=2.2, alpha=0.7, label="true handle path")
    if f"{obj}_prior" in P:
        p = P[f"{obj}_prior"]
        ax.plot(1e3 * p[:, 1], 1e3 * p[:, 0], color="#ff9f1c", lw=1.6, ls="--",
                label=f"prior ({res['extra'].get(obj, {}).get('prior', 'pre-planned')})")
    for r in cases:
        after = P.get(f"{r['case']}_true_after")
        if after is not None:
            ax.plot(1e3 * after[:, 1], 1e3 * after[:, 0], color=case_colour(r), lw=1.0, ls=":",
                    label=f"true path after the push ({case_label(r)} run)")
        log = res["logs"].get(r["case"])
        if log is None:
            continue
        g = gripper_path(log)
        ax.plot(1e3 * g[:, 1], 1e3 * g[:, 0], color=case_colour(r), lw=1.1,
                label=f"gripper, {case_label(r)}")
    ax.invert_xaxis()  # robot's view from above: +y (left) on the left
    ax.set_xlabel("world y (mm)")
    ax.set_ylabel("world x (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3, lw=0.5)
    ax.legend(fontsize=7)


def figure_imperfect(res):
    objs = list(dict.fromkeys(r["object"] for r in res["cases"]))
    fig, axes = plt.subplots(len(objs), 2, figsize=(12, 4.6 * len(objs)), layout="constrained",
                             squeeze=False)
    for row, obj in zip(axes, objs):
        cases = [r for r in res["cases"] if r["object"] == obj]
        _top_view(row[0], res, obj, cases)
        row[0].set_title(f"{obj}: top view (handle path, prior, gripper)", fontsize=9)
        for r in cases:
            log = res["logs"].get(r["case"])
            if log is not None:
                draw_progress(row[1], r, log, shade=False, label=outcome(r))
        row[1].legend(fontsize=7, loc="upper left")
        row[1].set_title(f"{obj}: joint position over time", fontsize=9)
    _title(fig, res, "Fig. 8 — imperfect priors: pre-planned arc with a wrong radius vs Tac-Man")
    return fig


def figure_unknown(res):
    cases = res["cases"]
    fig, axes = plt.subplots(len(cases), 4, figsize=(19, 4.2 * len(cases)), layout="constrained",
                             squeeze=False)
    P = res["paths"]
    views = ((1, 0, ("world y", "world x"), "top view"), (0, 2, ("world x", "world z"), "side view"),
             (1, 2, ("world y", "world z"), "front view (from the robot)"))
    for row, r in zip(axes, cases):
        log = res["logs"].get(r["case"])
        true = P.get(f"{r['object']}_true")
        for ax, (i, j, names, title) in zip(row[:3], views):
            ax.set_title(f"{r['object']}: {title}", fontsize=9)
            if true is not None:
                ax.plot(1e3 * true[:, i], 1e3 * true[:, j], color="#2e7d32", lw=2.2, alpha=0.7,
                        label="true handle path (kinematic model)")
            if log is not None:
                g = gripper_path(log)
                ax.plot(1e3 * g[:, i], 1e3 * g[:, j], color=METHOD_COLOUR["tacman"], lw=1.1,
                        label="gripper (Tac-Man, measured)")
                h = P.get(f"{r['case']}_handle")
                if h is not None:
                    ax.plot(1e3 * h[:, i], 1e3 * h[:, j], color="#7b2cbf", lw=0.9, ls=":",
                            label="handle (ground truth, from the joint)")
            if i == 1:
                ax.invert_xaxis()
            ax.set_xlabel(f"{names[0]} (mm)")
            ax.set_ylabel(f"{names[1]} (mm)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3, lw=0.5)
        row[0].legend(fontsize=7)
        if log is not None:
            draw_progress(row[3], r, log, label="joint position")
        row[3].set_title(f"{r['object']}\n{outcome(r)}", fontsize=9)
    _title(fig, res, "Fig. 9 — unknown priors: Tac-Man on the ice machine (slide + tilt) and the "
                     "vise (helix)")
    return fig


def figure_obsolescent(res):
    objs = list(dict.fromkeys(r["object"] for r in res["cases"]))
    fig, axes = plt.subplots(len(objs), 3, figsize=(16, 4.4 * len(objs)), layout="constrained",
                             squeeze=False)
    push = res.get("extra", {}).get("push", {})
    P = res["paths"]
    for row, obj in zip(axes, objs):
        cases = [r for r in res["cases"] if r["object"] == obj]
        for r in cases:
            log = res["logs"].get(r["case"])
            if log is None:
                continue
            draw_progress(row[0], r, log, shade=False, label=outcome(r))
            t = P.get(f"{r['case']}_t")
            xy = P.get(f"{r['case']}_base_xyyaw")
            if t is not None and xy is not None:
                d = 1e3 * np.hypot(xy[:, 0] - xy[0, 0], xy[:, 1] - xy[0, 1])
                c = case_colour(r)
                row[1].plot(t, d, color=c, lw=1.4, label=f"{case_label(r)}: |Δp| (mm)")
                row[1].plot(t, np.degrees(xy[:, 2] - xy[0, 2]), color=c, lw=1.0, ls="--",
                            label=f"{case_label(r)}: yaw (°)")
        _top_view(row[2], res, obj, cases)
        for ax in row[:2]:
            if push.get("duration", 0) > 0:
                ax.axvspan(push["start_time"], push["start_time"] + push["duration"],
                           color=SHADE["push"], alpha=0.6, lw=0, zorder=0,
                           label=f"push ({push.get('force_N', '?')} N)")
        row[0].legend(fontsize=7, loc="upper left")
        row[0].set_title(f"{obj}: joint position (relative to the carcass)", fontsize=9)
        row[1].set_xlabel("time (s)")
        row[1].set_ylabel("base displacement (mm) / yaw (°)")
        row[1].grid(alpha=0.3, lw=0.5)
        row[1].legend(fontsize=7)
        row[1].set_title(f"{obj}: carcass displacement", fontsize=9)
        row[2].set_title(f"{obj}: top view (true path at the start = before the push)", fontsize=9)
    _title(fig, res, "Fig. 10 — obsolescent priors: the object's base is pushed mid-task")
    return fig


def figure_imperfect_grasp(res):
    objs = list(dict.fromkeys(r["object"] for r in res["cases"]))
    fig, axes = plt.subplots(len(objs), 2, figsize=(13, 4.4 * len(objs)), layout="constrained",
                             squeeze=False)
    colours = plt.get_cmap("tab10")
    for row, obj in zip(axes, objs):
        cases = [r for r in res["cases"] if r["object"] == obj]
        true = res["paths"].get(f"{obj}_true")
        if true is not None:
            row[1].plot(1e3 * true[:, 1], 1e3 * true[:, 0], color="#2e7d32", lw=2.2, alpha=0.6,
                        label="true handle path")
        for k, r in enumerate(cases):
            log = res["logs"].get(r["case"])
            if log is None:
                continue
            draw_progress(row[0], r, log, shade=False, colour=colours(k),
                          label=f"{r['case']}: {outcome(r)}", threshold=(k == 0))
            g = gripper_path(log)
            row[1].plot(1e3 * g[:, 1], 1e3 * g[:, 0], color=colours(k), lw=1.0, label=r["case"])
        row[0].legend(fontsize=6.5, loc="upper left")
        row[0].set_title(f"{obj}: joint position over time", fontsize=9)
        row[1].invert_xaxis()
        straight = cases and cases[0].get("joint_type") == "prismatic"
        if not straight:
            row[1].set_aspect("equal", adjustable="datalim")
        row[1].set_xlabel("world y (mm)")
        row[1].set_ylabel("world x (mm)")
        row[1].grid(alpha=0.3, lw=0.5)
        row[1].legend(fontsize=6.5)
        row[1].set_title(f"{obj}: gripper paths (top view{', y stretched' if straight else ''})",
                         fontsize=9)
    _title(fig, res, "Fig. 15 — imperfect initial grasp and misaligned preliminary direction, Tac-Man")
    return fig


FIGURES = {"ambiguous_priors": figure_ambiguous, "imperfect_priors": figure_imperfect,
           "unknown_priors": figure_unknown, "obsolescent_priors": figure_obsolescent,
           "imperfect_grasp": figure_imperfect_grasp}


def make_figure(folder, out=None) -> Path:
    """Draws the figure of the results in ``folder`` to ``out`` (default FOLDER/EXPERIMENT.png)."""
    res = load_results(folder)
    fig = FIGURES[res["experiment"]](res)
    out = Path(out) if out is not None else Path(folder) / f"{res['experiment']}.png"
    save_png_atomic(fig, out, DPI)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path, help="an experiment script's --out folder")
    parser.add_argument("-o", "--out", type=Path, help="PNG (default FOLDER/EXPERIMENT.png)")
    args = parser.parse_args(argv)
    try:
        out = make_figure(args.folder, args.out)
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 1
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
