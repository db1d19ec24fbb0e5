"""Draw one Tac-Man episode log (.npz from tacman_drake.evaluation.EpisodeLog.save) as one PNG.

Reads the log only (never re-simulates) and draws, top to bottom:

1. Progress: the object's joint position vs time (mm for prismatic, degrees for revolute), the
   success threshold (dashed), the controller stages shaded (grasp/calibrate grey, execute blue,
   recover orange), the completed-cycle count (step line, right axis; recoveries are numbered
   at the top), the time of success and the moments A, B, ... of the marker panels.
2. Constraints vs their α-bounds (``bounds``, dashed red): ΔN_max and ΔS_max (mm), f_s (–) and
   f_d (mm), the contact threshold ε dotted in the ΔN panel; recoveries shaded. Baselines (no
   controller, constraints all NaN) get a note instead.
3. Marker displacement (as in the paper's Fig. 13) for both pads at ``--moments`` moments:
   hollow circles = reference (rest) marker positions p_SM (y, z), filled dots = current
   positions with the tangential displacement exaggerated ×``--scale`` (dot at
   rest + scale·(p − rest), arrow from reference to it), coloured by ΔN (shared colour bar,
   mm); markers not in contact (|ΔN| < ε at that moment: constraints[:, 4] if finite and > 0,
   else 0.25 mm) are small grey dots without an arrow. Sensor frame S, axes in mm, equal aspect.

Choice of moments (N = ``--moments``): the "active" part of the episode is its execute/recover
samples, plus a final done/fault sample (for a baseline: the samples with the grasp force at
≥ 95 % of its maximum). With N ≥ 2 the first and the last active sample are always shown. If
the controller recovered, the other slots go to recoveries, most severe first (severity = the
largest constraint/bound ratio when recovery triggered), skipping recoveries closer than
span/(2N) to a moment already chosen (so a start-up transient does not crowd the start): each
is shown as a pair, the sample at which a constraint reached its bound ("recovery k triggered",
the contact that made the controller stop) and the first sample after the recovery ("recovery k
done", the contact restored by the Kabsch correction). Without recoveries the moments are
evenly spaced in time; slots still left are filled by bisecting the largest gaps.

Usage:  python analysis/plot_episode.py RUN.npz -o RUN.png [--moments 4] [--scale 5] [--dpi 110]

Exit status 0 on success; a missing file, a file that is not an episode log (the missing keys
are named) or an empty log stop with a message and exit status 1.
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import matplotlib

matplotlib.use("Agg")  # before pyplot: never needs a display
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from tacman_drake import episode_log  # noqa: E402  (pydrake-free)
from tacman_drake.episode_log import EpisodeLogError, runs  # noqa: E402
from tacman_drake.io import save_png_atomic  # noqa: E402
from tacman_drake.schema import Stage  # noqa: E402

# Controller stage codes, from the one definition.
GRASP, CALIBRATE, EXECUTE, RECOVER, DONE, FAULT = (int(s) for s in Stage)
DEFAULT_EPSILON = 0.25e-3  # m; contact threshold when the log carries none (baselines)


COLOUR = {"execute": "#cfe0f5", "recover": "#fbc98e", "grasp": "#e6e6e6", "progress": "#1f3b73",
          "bound": "#c62828", "cycles": "#6a3d9a", "arrow": "#e8710a", "rest": "#3465a4",
          "inactive": "#a0a0a0", "moment": "#444444", "signal": "#1f3b73"}
CMAP = "viridis"


# ------------------------------------------------------------------------------------------
# Loading and validation.

def load_log(path) -> dict:
    """:func:`tacman_drake.episode_log.load_log`; SystemExit with its message if the file is unusable."""
    try:
        return episode_log.load_log(path)
    except EpisodeLogError as e:
        raise SystemExit(f"error: {e}") from None


# ------------------------------------------------------------------------------------------
# Episode structure.

def has_controller(log) -> bool:
    return bool(np.any(log["stage"] >= 0))


def active_indices(log) -> np.ndarray:
    """Samples of the execution/recovery part, including a final done/fault sample (for a
    baseline: grasp force ≥ 95 % of its max)."""
    stage = log["stage"]
    if has_controller(log):
        idx = np.flatnonzero(np.isin(stage, (EXECUTE, RECOVER, DONE, FAULT)))
    else:
        f = log["grasp_force"]
        idx = np.flatnonzero(f >= 0.95 * np.nanmax(f)) if np.nanmax(f) > 0 else np.array([], int)
    return idx if idx.size else np.arange(len(stage))


def recoveries(log):
    """One dict per recovery: trigger index, resume index (None if the log ends in recovery),
    severity (max constraint/bound at the trigger), the constraint that hit its bound, number."""
    out = []
    b = log["bounds"]
    names = ("ΔN", "ΔS", "f_s", "f_d")
    for k, (i0, i1) in enumerate(runs(log["stage"] == RECOVER), start=1):
        c = log["constraints"][i0, :4]
        ratio = np.where(b > 0, c / np.where(b > 0, b, 1.0), np.nan)
        j = int(np.nanargmax(ratio)) if np.any(np.isfinite(ratio)) else None
        out.append(dict(number=k, trigger=int(i0), resume=int(i1) if i1 < len(log["t"]) else None,
                        severity=float(ratio[j]) if j is not None else 0.0,
                        cause=names[j] if j is not None else "?"))
    return out


def choose_moments(log, n: int):
    """[(index, label)] sorted by time; see the module docstring for the rule."""
    if n < 1:
        return []
    active = active_indices(log)
    t = log["t"]
    picks = {}
    if n >= 2:
        picks[int(active[0])] = "start of execution" if has_controller(log) else "grasp closed"
        picks.setdefault(int(active[-1]), "end of log")
    slots = n - len(picks)
    t_lo, t_hi = t[active[0]], t[active[-1]]
    min_sep = (t_hi - t_lo) / (2 * n)  # keep recovery pairs apart from the other moments

    def uncrowded(i):
        return all(abs(t[i] - t[j]) >= min_sep for j in picks)

    by_severity = sorted(recoveries(log), key=lambda r: -r["severity"])
    for relaxed in (False, True):
        for r in by_severity:
            if slots <= 0:
                break
            if r["trigger"] in picks or not (relaxed or uncrowded(r["trigger"])):
                continue
            picks[r["trigger"]] = f"recovery {r['number']} triggered ({r['cause']} at bound)"
            slots -= 1
            if slots > 0 and r["resume"] is not None and r["resume"] not in picks:
                picks[r["resume"]] = f"recovery {r['number']} done"
                slots -= 1
    if slots > 0 and len(picks) <= 2:  # no recovery shown: spread the moments evenly in time
        for tq in np.linspace(t_lo, t_hi, n)[1:-1]:
            free = np.array([i for i in active if int(i) not in picks])
            if free.size:
                i = int(free[np.argmin(np.abs(t[free] - tq))])
                picks[i] = "evenly spaced"
    if n == 1 and not picks:
        picks[int(active[-1])] = "end of log"
    while len(picks) < min(n, active.size):  # fill evenly: bisect the largest gap in time
        chosen = sorted(picks)
        edges = [int(active[0])] + chosen + [int(active[-1])]
        best, best_gap = None, -1.0
        for a, b in zip(edges[:-1], edges[1:]):
            cands = active[(active > a) & (active < b)] if a != b else active[:0]
            if a == b or not cands.size:
                continue
            mid = cands[np.argmin(np.abs(t[cands] - 0.5 * (t[a] + t[b])))]
            gap = min(t[mid] - t[a], t[b] - t[mid])
            if gap > best_gap:
                best, best_gap = int(mid), gap
        if best is None:
            rest = [int(i) for i in active if int(i) not in picks]
            if not rest:
                break
            best = rest[0]
        picks[best] = "gap filler"
    return sorted(picks.items())


def _stage_name(code: int) -> str:
    return {GRASP: "grasp", CALIBRATE: "calibrate", EXECUTE: "execute", RECOVER: "recover",
            DONE: "done", FAULT: "fault"}.get(int(code), "baseline")


def epsilon_at(log, i: int) -> float:
    e = log["constraints"][i, 4]
    return float(e) if np.isfinite(e) and e > 0 else DEFAULT_EPSILON


# ------------------------------------------------------------------------------------------
# Drawing.

def _shade_stages(ax, log, *, label=False, recover_only=False):
    t, stage = log["t"], log["stage"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.05
    spans = [((stage == RECOVER), COLOUR["recover"], 0.3 if recover_only else 0.55, "recover")]
    if not recover_only:
        spans += [((stage == EXECUTE), COLOUR["execute"], 0.6, "execute"),
                  (((stage == GRASP) | (stage == CALIBRATE)), COLOUR["grasp"], 0.6, "grasp / calibrate")]
    handles = []
    for mask, colour, alpha, name in spans:
        rr = runs(mask)
        for i0, i1 in rr:
            ax.axvspan(t[i0] - dt / 2, t[i1 - 1] + dt / 2, color=colour, alpha=alpha, lw=0, zorder=0)
        if rr and label:
            handles.append(Patch(color=colour, alpha=alpha, label=name))
    return handles


def _moment_lines(ax, log, moments, *, letters=False):
    for k, (i, _) in enumerate(moments):
        ax.axvline(log["t"][i], color=COLOUR["moment"], lw=0.8, ls=":", zorder=1)
        if letters:
            ax.annotate(chr(ord("A") + k), (log["t"][i], 1.0), xycoords=("data", "axes fraction"),
                        xytext=(0, 2), textcoords="offset points", ha="center", va="bottom",
                        fontsize=9, fontweight="bold", color=COLOUR["moment"])


def draw_progress(ax, log, moments):
    meta, t = log["meta"], log["t"]
    revolute = str(meta.get("joint_type", "prismatic")) == "revolute"
    unit, k = ("°", 180 / math.pi) if revolute else ("mm", 1e3)
    target = meta.get("target")
    if target is None:
        target = math.radians(60.0) if revolute else 0.25
    handles = _shade_stages(ax, log, label=True)
    (line,) = ax.plot(t, k * log["q_object"], color=COLOUR["progress"], lw=1.8,
                      label="joint position (ground truth)")
    thr = ax.axhline(k * target, color=COLOUR["bound"], ls="--", lw=1.2,
                     label=f"success threshold ({k * target:.0f} {unit})")
    hs = [line, thr]
    tts = meta.get("time_to_success_s")
    if tts is not None:
        hs.append(ax.axvline(tts, color="#2e7d32", ls="-.", lw=1.1, label=f"success at {tts:.2f} s"))
    _moment_lines(ax, log, moments, letters=True)
    ax.set_xlim(t[0] - 0.01 * (t[-1] - t[0] + 1e-9), t[-1] + 0.01 * (t[-1] - t[0] + 1e-9))
    top = max(k * target, float(np.nanmax(k * log["q_object"])))
    bottom = min(0.0, float(np.nanmin(k * log["q_object"])))
    ax.set_ylim(bottom - 0.04 * (top - bottom), top + 0.12 * (top - bottom))
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{'door angle' if revolute else 'drawer opening'} ({unit})"
                  if meta.get("scenario") else f"progress ({unit})")
    ax.grid(alpha=0.3, lw=0.5)

    if has_controller(log) and np.any(log["cycles"] > 0):
        ax2 = ax.twinx()
        c = np.where(log["cycles"] >= 0, log["cycles"], np.nan)
        (cl,) = ax2.step(t, c, where="post", color=COLOUR["cycles"], lw=1.0, alpha=0.8,
                         label=f"completed cycles (right axis; {int(np.nanmax(c))} in all)")
        ax2.set_ylabel("completed cycles", color=COLOUR["cycles"])
        ax2.tick_params(axis="y", colors=COLOUR["cycles"])
        cmax = max(1.0, float(np.nanmax(c)))
        ax2.set_ylim(-0.04 * cmax, 1.12 * cmax)
        ax2.yaxis.get_major_locator().set_params(integer=True)
        hs.append(cl)
        rec = recoveries(log)
        every = max(1, math.ceil(len(rec) / 15))
        for r in rec:
            if (r["number"] - 1) % every == 0 or r["number"] == len(rec):
                ax.annotate(str(r["number"]), (t[r["trigger"]], 0.985), xycoords=("data", "axes fraction"),
                            ha="left", va="top", fontsize=7, color="#9a4a00")
        if rec:
            for h in handles:
                if h.get_label() == "recover":
                    h.set_label("recover (recovery number at the top)")
    elif has_controller(log):
        hs.append(Line2D([], [], ls="", label="no recovery: 0 cycles"))
    else:
        ax.text(0.01, 0.97, "baseline: no controller stages or cycles logged", transform=ax.transAxes,
                ha="left", va="top", fontsize=8, color="#555555")
    ax.legend(handles=hs + handles, loc="upper left", bbox_to_anchor=(0.0, 0.93), fontsize=7.5,
              ncol=2, framealpha=0.9)


CONSTRAINT_PANELS = (  # column, bound index, title, unit scale, unit label, bound name
    (0, 0, "ΔN_max: max normal deformation", 1e3, "mm", "α·e_n"),
    (1, 1, "ΔS_max: max shear vs rest", 1e3, "mm", "α·e_s"),
    (2, 2, "f_s = max ΔS/ΔN: slip ratio", 1.0, "–", "α·δ0"),
    (3, 3, "f_d: mean drift from C₁", 1e3, "mm", "α·d"),
)


def draw_constraints(subfig, log, moments):
    c = log["constraints"]
    if not np.any(np.isfinite(c[:, :4])):
        ax = subfig.subplots()
        ax.axis("off")
        ax.text(0.5, 0.5, "Constraints vs α-bounds: skipped — not logged for this method (a baseline "
                          "without a Tac-Man controller state: constraints are all NaN).",
                ha="center", va="center", fontsize=10, color="#555555", transform=ax.transAxes)
        return
    axes = subfig.subplots(1, 4, sharex=True)
    t = log["t"]
    live = (np.isin(log["stage"], (EXECUTE, RECOVER, DONE, FAULT)) if has_controller(log)
            else np.ones(len(t), bool))
    for ax, (col, b, title, k, unit, bname) in zip(axes, CONSTRAINT_PANELS):
        y = np.where(live, c[:, col], np.nan) * k
        _shade_stages(ax, log, recover_only=True)
        _moment_lines(ax, log, moments)
        ax.plot(t, y, color=COLOUR["signal"], lw=1.1)
        bound = k * log["bounds"][b]
        ax.axhline(bound, color=COLOUR["bound"], ls="--", lw=1.1)
        if col == 0:
            eps = np.where(live, c[:, 4], np.nan) * k
            if np.any(np.isfinite(eps)):
                ax.plot(t, eps, color="#777777", ls=":", lw=1.0)
                e = float(np.nanmax(eps))
                ax.text(0.98, e, f"contact threshold ε = {e:.2f} mm", transform=ax.get_yaxis_transform(),
                        ha="right", va="bottom", fontsize=7, color="#666666")
        ymax = np.nanmax(y) if np.any(np.isfinite(y)) else 0.0
        ax.set_ylim(0, 1.18 * max(bound, ymax, 1e-12))
        ax.set_title(f"{title}\nbound {bname} = {bound:.3g}{'' if unit == '–' else ' ' + unit}",
                     fontsize=8.5)
        ax.set_ylabel(unit if unit != "–" else "ratio (–)", fontsize=8)
        ax.set_xlabel("time (s)", fontsize=8)
        ax.tick_params(labelsize=7.5)
        ax.grid(alpha=0.3, lw=0.5)


def draw_markers(subfig, log, moments, scale: float):
    rest = log["markers_rest"][:, 1:] * 1e3  # (n, 2) y, z in mm
    pads = (("left pad", log["markers_left"]), ("right pad", log["markers_right"]))
    n_m = max(1, len(moments))
    axes = np.atleast_2d(subfig.subplots(2, n_m, sharex=True, sharey=True, squeeze=False))

    # shared colour scale and limits over everything shown
    dn_in = []
    tips = [rest]
    for _, m in pads:
        for i, _ in moments:
            eps = epsilon_at(log, i)
            dn = np.abs(m[i, :, 0])
            tips.append(rest + scale * (m[i, :, 1:] * 1e3 - rest))
            dn_in.append(dn[dn >= eps] * 1e3)
    dn_all = np.concatenate(dn_in) if dn_in else np.array([])
    vmin = min(epsilon_at(log, i) for i, _ in moments) * 1e3 if moments else 0.0
    vmax = float(dn_all.max()) if dn_all.size else vmin + 1.0
    norm = Normalize(vmin=vmin, vmax=max(vmax, vmin + 1e-3))
    tips = np.concatenate(tips)
    tips = tips[np.all(np.isfinite(tips), axis=1)]
    lo, hi = (tips.min(axis=0), tips.max(axis=0)) if len(tips) else (np.zeros(2), np.ones(2))
    pitch = _pitch(rest)
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) + 0.7 * pitch

    sc = None
    for row, (pad, m) in enumerate(pads):
        for colm, (i, label) in enumerate(moments):
            ax = axes[row, colm]
            eps = epsilon_at(log, i)
            dn = np.abs(m[i, :, 0])
            yz = m[i, :, 1:] * 1e3
            tip = rest + scale * (yz - rest)
            on = dn >= eps
            ax.scatter(rest[:, 0], rest[:, 1], s=40, facecolors="none", edgecolors=COLOUR["rest"],
                       linewidths=0.9, zorder=2)
            ax.scatter(tip[~on, 0], tip[~on, 1], s=6, color=COLOUR["inactive"], zorder=3)
            if on.any():
                d = tip[on] - rest[on]
                sc = ax.scatter(tip[on, 0], tip[on, 1], s=14, c=dn[on] * 1e3, cmap=CMAP, norm=norm,
                                edgecolors="none", zorder=4)
                ax.quiver(rest[on, 0], rest[on, 1], d[:, 0], d[:, 1], angles="xy", scale_units="xy",
                          scale=1.0, color=COLOUR["arrow"], width=0.0075, headwidth=3.2,
                          headlength=3.6, headaxislength=3.2, zorder=5)
            ds = np.linalg.norm(yz - rest, axis=1)
            ds_max = float(ds[on].max()) if on.any() else 0.0
            ax.text(0.02, 0.02, f"{int(on.sum())}/{len(on)} in contact · ΔS_max {ds_max:.2f} mm",
                    transform=ax.transAxes, fontsize=7, ha="left", va="bottom",
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
            ax.set_xlim(centre[0] - half, centre[0] + half)
            ax.set_ylim(centre[1] - half, centre[1] + half)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7.5)
            ax.set_facecolor("#f4f4f4")
            if row == 0:
                tag = f"  [{_stage_name(log['stage'][i])}]" if has_controller(log) else ""
                ax.set_title(f"{chr(ord('A') + colm)}  t = {log['t'][i]:.2f} s{tag}\n{label}", fontsize=8.5)
            if row == 1:
                ax.set_xlabel("y_S (mm)", fontsize=8)
            if colm == 0:
                ax.set_ylabel(f"{pad}\nz_S (mm)", fontsize=9)
    if sc is not None:
        cb = subfig.colorbar(sc, ax=axes, shrink=0.85, pad=0.015, aspect=30)
        cb.set_label("ΔN, normal deformation (mm)", fontsize=8)
        cb.ax.tick_params(labelsize=7.5)
    legend = [Line2D([], [], marker="o", ls="", mfc="none", mec=COLOUR["rest"],
                     label="reference (rest) p_SM"),
              Line2D([], [], marker="o", ls="", color=plt.get_cmap(CMAP)(0.7), mec="k", mew=0.3,
                     label=f"current, displacement ×{scale:g}, colour = ΔN"),
              Line2D([], [], marker="o", ls="", color=COLOUR["inactive"], ms=3.5,
                     label="not in contact (|ΔN| < ε)"),
              Line2D([], [], color=COLOUR["arrow"], lw=1.5, label=f"displacement ×{scale:g}")]
    subfig.legend(handles=legend, loc="outside lower center", ncol=4, fontsize=8, frameon=False)


def _pitch(rest: np.ndarray) -> float:
    if len(rest) < 2:
        return 1.0
    d = np.linalg.norm(rest[:, None, :] - rest[None, :, :], axis=-1)
    d[d == 0] = np.inf
    p = float(np.min(d))
    return p if np.isfinite(p) else 1.0


def make_figure(log, *, n_moments: int = 4, scale: float = 5.0, source: str = ""):
    meta = log["meta"]
    moments = choose_moments(log, n_moments)
    n_m = max(1, len(moments))
    width = max(13.0, 3.1 * n_m + 1.6)
    marker_h = 2 * 0.9 * (width - 2.2) / n_m + 1.5
    constraints_h = 2.5 if np.any(np.isfinite(log["constraints"][:, :4])) else 0.45
    fig = plt.figure(figsize=(width, 1.0 + 3.3 + constraints_h + marker_h), layout="constrained")
    top, mid, bot = fig.subfigures(3, 1, height_ratios=[3.3, constraints_h, marker_h], hspace=0.02)

    draw_progress(top.subplots(), log, moments)
    draw_constraints(mid, log, moments)
    if constraints_h > 1:
        mid.suptitle("Stable-contact constraints vs their α-bounds (dashed); recoveries shaded",
                     fontsize=10, x=0.01, ha="left")
    if moments:
        draw_markers(bot, log, moments, scale)
        bot.suptitle(f"Marker displacement in each pad's sensor frame (as in Fig. 13), tangential "
                     f"displacement exaggerated ×{scale:g} — moments A–{chr(ord('A') + n_m - 1)} "
                     f"are marked in the progress plot", fontsize=10, x=0.01, ha="left")

    success = meta.get("success")
    tts = meta.get("time_to_success_s")
    verdict = "SUCCESS" if success else ("FAILED" if success is not None else "success ?")
    line1 = (f"{meta.get('scenario', '?')} · {meta.get('method', '?')} · {verdict} · time to success "
             f"{f'{tts:.2f} s' if tts is not None else '—'}")
    bits = []
    if meta.get("joint_type"):
        revolute = meta["joint_type"] == "revolute"
        k, u = (180 / math.pi, "°") if revolute else (1e3, " mm")
        if meta.get("progress") is not None and meta.get("target") is not None:
            bits.append(f"{meta['joint_type']} joint: {k * meta['progress']:.1f}{u} "
                        f"of {k * meta['target']:.0f}{u}")
    if meta.get("cycles") is not None:
        bits.append(f"{meta['cycles']} cycle{'' if meta['cycles'] == 1 else 's'}")
    if meta.get("termination"):
        bits.append(f"termination: {meta['termination']}")
    if meta.get("max_slip_mm") is not None:
        bits.append(f"max slip {meta['max_slip_mm']:.2f} mm")
    bits.append(f"{len(log['t'])} samples, {log['t'][-1]:.2f} s")
    if source:
        bits.append(source)
    fig.suptitle(line1 + "\n" + " · ".join(bits), fontsize=12.5, fontweight="bold")
    fig.get_layout_engine().set(h_pad=0.06, w_pad=0.06)
    return fig


def save_atomic(fig, out: Path, dpi: float):
    """The PNG in a 256-colour palette that keeps the ΔN colour map smooth
    (:func:`tacman_drake.io.save_png_atomic`)."""
    ramp = np.asarray(plt.get_cmap(CMAP)(np.linspace(0, 1, 64)))[:, :3]
    save_png_atomic(fig, out, dpi, ramp=ramp)


def parse_args(argv=None):
    doc = __doc__.split("\n\n")
    p = argparse.ArgumentParser(prog="plot_episode.py", description=doc[0],
                                epilog="\n\n".join(doc[1:-2]),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, help="episode log (.npz) written by EpisodeLog.save")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="output PNG (default: the log's path with .png)")
    p.add_argument("--moments", type=int, default=4, metavar="N",
                   help="number of moments for the marker panels (default 4)")
    p.add_argument("--scale", type=float, default=5.0,
                   help="exaggeration of the marker displacement arrows (default 5, as in the paper)")
    p.add_argument("--dpi", type=float, default=110.0, help="PNG resolution (default 110)")
    a = p.parse_args(argv)
    if a.moments < 1:
        p.error("--moments must be ≥ 1")
    if not (a.scale > 0 and math.isfinite(a.scale)):
        p.error("--scale must be a positive number")
    if not (a.dpi > 0 and math.isfinite(a.dpi)):
        p.error("--dpi must be a positive number")
    return a


def main(argv=None) -> int:
    args = parse_args(argv)
    log = load_log(args.log)
    out = args.output if args.output is not None else args.log.with_suffix(".png")
    fig = make_figure(log, n_moments=args.moments, scale=args.scale, source=args.log.name)
    try:
        save_atomic(fig, out, args.dpi)
    except OSError as e:
        raise SystemExit(f"error: cannot write {out}: {e}")
    finally:
        plt.close(fig)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
