"""Evaluation-suite figures (the paper's Fig. 14 and Fig. 17) from ``tacman-drake eval`` results.

Reads one or more JSONL files written by ``tacman-drake eval`` (one line per episode, with
``category``, ``method``, ``sr_w``, ``success``, ``time_to_success_s``; a later line for the same
episode key wins, a partial last line is ignored) and writes:

- ``--out``: grouped bars of SR_W, mean ± std over each category's objects (%), one bar per
  method, per category (prismatic, revolute, PB-2 … PB-5), the mean over every bar and the
  episode count n under every category (Fig. 14);
- ``--time_out``: simulated time to success per category and method, a box over the successful
  episodes with every success drawn as a dot, and the failures counted under it (Fig. 17);
- ``--table``: the markdown table of :func:`tacman_drake.batch.suite.table_markdown` (SR_W per
  category and method, the FlowBot3D row kept as not run, success rate and time to success).

With ``--robust`` (results of ``--suite robust``): ``--out`` is one heat-map panel per method,
SR_W (mean over the category's objects, %) per perturbation row and category, each cell
labelled with its mean and, where not every episode reached the target, successes / episodes
(grey: not run yet); ``--table`` is :func:`tacman_drake.batch.suite.robust_table_markdown`.

Categories or methods absent from the file are simply absent from the figures. Never
re-simulates; PNGs are reduced to a 256-colour palette and written atomically.

    python analysis/plot_suite.py results/eval_paper.jsonl --out docs/figures/suite_srw.png \\
        --time_out docs/figures/suite_time.png --table docs/figures/suite.md
    python analysis/plot_suite.py docs/results/eval_robust.jsonl --robust --out docs/figures/robust.png \
        --table docs/results/eval_robust.md
"""

import argparse
import io
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tacman_drake.batch import store  # noqa: E402
from tacman_drake.io import atomic_output, write_text_atomic  # noqa: E402
from tacman_drake.batch.suite import (  # noqa: E402
    FLOWBOT,
    FLOWBOT_NOTE,
    latest_records,
    method_label,
    order_categories,
    order_methods,
    robust_table_markdown,
    summarize,
    summarize_rows,
    table_markdown,
)

COLORS = {"tacman": "tab:blue", "servo": "tab:red", "preplanned": "tab:orange", "impedance": "tab:green"}
OTHER_COLORS = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def load(paths) -> list:
    """The latest record of every episode over ``paths`` (in order: a later file wins).

    SystemExit naming the file for a missing file, or when no file holds a record.
    """
    records = []
    for path in paths:
        path = Path(path)
        if not path.is_file():
            raise SystemExit(f"plot_suite: no such file: {path}")
        records += store.read_jsonl(path, who="plot_suite")
    records = latest_records(records)
    if not records:
        raise SystemExit(f"plot_suite: no eval records in {', '.join(str(p) for p in paths)}")
    return records


def _colors(methods) -> dict:
    others = iter(OTHER_COLORS * 4)
    return {m: COLORS.get(m) or next(others) for m in methods}


def _layout(stats):
    cats = order_categories(c for c, _ in stats)
    methods = order_methods(m for _, m in stats)
    width = 0.8 / max(len(methods), 1)
    offsets = {m: (k - (len(methods) - 1) / 2) * width for k, m in enumerate(methods)}
    return cats, methods, width, offsets


def _tick(cat, methods, stats) -> str:
    """``prismatic\nn = 25`` (or ``n = 25/25/20`` in method order when the counts differ), plus
    the errors (episodes that raised, not in n) if there are any."""
    ns = [str(stats[(cat, m)].n) for m in methods if (cat, m) in stats]
    errors = sum(stats[(cat, m)].errors for m in methods if (cat, m) in stats)
    return (f"{cat}\nn = {ns[0] if len(set(ns)) == 1 else '/'.join(ns)}"
            + (f"\n+{errors} error" + ("s" if errors > 1 else "") if errors else ""))


def plot_srw(stats, out, *, dpi: int = 100, source: str = "") -> Path:
    """Fig. 14: SR_W mean ± std (%) per category, grouped bars per method, each object's SR_W as
    a dot on its bar; the mean over each bar, n (episodes) under each category."""
    cats, methods, width, offsets = _layout(stats)
    colors = _colors(methods)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.35 * len(cats) + 2.5), 4.2), constrained_layout=True)
    for m in methods:
        for i, c in enumerate(cats):
            s = stats.get((c, m))
            if s is None:
                continue
            x = i + offsets[m]
            if s.n == 0 or s.mean_sr_w is None:
                ax.text(x, 2, f"{s.errors} err" if s.errors else "—", ha="center", va="bottom",
                        fontsize=7, rotation=90, color="0.3")
                continue
            mean, std = 100 * s.mean_sr_w, 100 * s.std_sr_w
            ax.bar(x, mean, width * 0.92, yerr=std, capsize=3, color=colors[m], ecolor="0.2",
                   error_kw={"lw": 1})
            ax.text(x, mean + std + 1.5, f"{mean:.0f}", ha="center", va="bottom", fontsize=6.5, color="0.25")
            if s.sr_ws:  # every object, spread evenly across the bar (the bars hide bimodal cells)
                xs = x + width * 0.3 * (np.linspace(-1, 1, len(s.sr_ws)) if len(s.sr_ws) > 1 else np.zeros(1))
                ax.scatter(xs, 100 * np.asarray(s.sr_ws), s=5, color="0.1", alpha=0.55, lw=0, zorder=3)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colors[m]) for m in methods]
    labels = [method_label(m) for m in methods]
    handles.append(plt.Rectangle((0, 0), 1, 1, fc="white", ec="0.6", hatch="//"))
    labels.append(f"{FLOWBOT}: {FLOWBOT_NOTE}")
    fig.legend(handles, labels, fontsize=7, loc="outside lower center", ncol=2, frameon=False)
    ax.set_xticks(range(len(cats)), [_tick(c, methods, stats) for c in cats])
    ax.set_xlim(-0.6, len(cats) - 0.4)
    ax.set_ylim(0, 128)
    ax.set_yticks(range(0, 101, 20))
    ax.set_ylabel("SR_W (%), mean ± std over objects")
    ax.axhline(100, color="0.7", lw=0.8, ls=":")
    ax.grid(axis="y", alpha=0.3)
    ax.set_title("Distance-weighted success rate per object category (cf. Fig. 14)"
                 + (f"\n{source}" if source else ""), fontsize=10)
    return save_png(fig, out, dpi)


def plot_time(stats, out, *, dpi: int = 100, source: str = "") -> Path:
    """Fig. 17: simulated time to success per category and method (box over the successes, every
    success as a dot), failures counted under each group."""
    cats, methods, width, offsets = _layout(stats)
    colors = _colors(methods)
    rng = np.random.default_rng(0)  # the dots' horizontal jitter, the same on every run
    fig, ax = plt.subplots(figsize=(max(6.0, 1.35 * len(cats) + 2.5), 4.2), constrained_layout=True)
    t_max = max((max(s.times_to_success_s) for s in stats.values() if s.times_to_success_s), default=1.0)
    for m in methods:
        for i, c in enumerate(cats):
            s = stats.get((c, m))
            if s is None:
                continue
            x = i + offsets[m]
            t = np.asarray(s.times_to_success_s, dtype=float)
            if t.size:
                ax.boxplot([t], positions=[x], widths=width * 0.8, showfliers=False, patch_artist=True,
                           boxprops={"facecolor": colors[m], "alpha": 0.35, "edgecolor": colors[m]},
                           medianprops={"color": "0.1"}, whiskerprops={"color": colors[m]},
                           capprops={"color": colors[m]})
                ax.plot(x + rng.uniform(-0.25, 0.25, t.size) * width, t, "o", ms=3, color=colors[m],
                        alpha=0.8)
            failed = s.failures + s.errors
            ax.text(x, -0.04 * t_max, f"{t.size}✓\n{failed}✗" if failed else f"{t.size}✓", ha="center",
                    va="top", fontsize=6.5, color="tab:red" if failed else "0.3")
    handles = [plt.Line2D([], [], marker="s", ls="", ms=8, color=colors[m], alpha=0.6) for m in methods]
    fig.legend(handles, [method_label(m) for m in methods], fontsize=7, loc="outside lower center",
               ncol=max(len(methods), 1), frameon=False)
    ax.set_xticks(range(len(cats)), cats)
    ax.set_xlim(-0.6, len(cats) - 0.4)
    ax.set_ylim(-0.16 * t_max, 1.08 * t_max)
    ax.set_yticks([y for y in ax.get_yticks() if 0 <= y <= 1.08 * t_max])
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_ylabel("simulated time to success (s)")
    ax.grid(axis="y", alpha=0.3)
    if not any(s.times_to_success_s for s in stats.values()):
        ax.text(0.5, 0.5, "no successful episode", transform=ax.transAxes, ha="center", color="0.4")
    ax.set_title("Time for completing tasks in simulation (cf. Fig. 17); ✓ successes, ✗ failures and errors"
                 + (f"\n{source}" if source else ""), fontsize=10)
    return save_png(fig, out, dpi)


def plot_robust(records, out, *, dpi: int = 100, source: str = "") -> Path:
    rows = summarize_rows(records)
    if not rows:
        raise SystemExit("plot_robust: no record with a perturbation row (run --suite robust)")
    cats = order_categories({c for stats in rows.values() for c, _ in stats})
    methods = order_methods({m for stats in rows.values() for _, m in stats})
    names = list(rows)
    fig, axes = plt.subplots(1, len(methods), figsize=(1.2 + 1.05 * len(cats) * len(methods) + 1.2,
                                                       0.9 + 0.34 * len(names)),
                             squeeze=False, sharey=True)
    cmap = plt.get_cmap("RdYlGn").copy()
    cmap.set_bad("0.85")
    for ax, m in zip(axes[0], methods):
        grid = np.full((len(names), len(cats)), np.nan)
        for i, row in enumerate(names):
            for j, c in enumerate(cats):
                st = rows[row].get((c, m))
                if st is None or st.n == 0:
                    continue
                grid[i, j] = 100 * st.mean_sr_w
                label = f"{grid[i, j]:.0f}" + ("" if st.successes == st.n else f"\n{st.successes}/{st.n}")
                ax.text(j, i, label, ha="center", va="center", fontsize=7,
                        color="black" if grid[i, j] > 35 else "white")
        ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, vmin=0, vmax=100, aspect="auto")
        ax.set_xticks(range(len(cats)), cats, fontsize=8)
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.set_title(method_label(m), fontsize=10)
        ax.tick_params(length=0)
    fig.suptitle("Robustness suite: SR_W (%) per perturbation and category\n"
                 "k/n: successes, where not every episode succeeded; grey: not run"
                 + (f"\n{source}" if source else ""), fontsize=9)
    fig.tight_layout()
    return save_png(fig, out, dpi)


def save_png(fig, out, dpi: int) -> Path:
    """PNG reduced to a 256-colour palette, written to a temporary file next to ``out`` and
    renamed over it."""
    from PIL import Image  # a matplotlib dependency

    out = Path(out)
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png", facecolor="white")
    plt.close(fig)
    buf.seek(0)
    with Image.open(buf) as im:
        img = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    with atomic_output(out) as tmp:
        img.save(tmp, format="PNG", optimize=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="plot_suite.py", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("jsonl", nargs="+", help="results of tacman-drake eval")
    parser.add_argument("--out", "-o", type=Path, default=Path("suite_srw.png"), help="SR_W bar plot (PNG)")
    parser.add_argument("--time_out", type=Path, default=None,
                        help="time-to-success plot (PNG; default: beside --out, suite_time.png)")
    parser.add_argument("--table", type=Path, default=None, help="markdown table (default: --out with .md)")
    parser.add_argument("--dpi", type=int, default=100)
    parser.add_argument("--robust", action="store_true",
                        help="the robustness suite's figure instead: a heat map per method of SR_W per "
                             "perturbation row and category at --out, its table at --table")
    args = parser.parse_args(argv)
    if args.robust:
        records = load(args.jsonl)
        source = f"from {', '.join(Path(p).name for p in args.jsonl)}"
        table = args.table or args.out.with_suffix(".md")
        plot_robust(records, args.out, dpi=args.dpi, source=source)
        write_text_atomic(table, robust_table_markdown(records, title=f"Suite `robust`: {source}"))
        print(f"wrote {args.out} and {table}")
        return 0
    time_out = args.time_out or args.out.with_name("suite_time.png")
    table = args.table or args.out.with_suffix(".md")
    records = load(args.jsonl)
    stats = summarize(records)
    source = f"{len(records)} episodes from {', '.join(Path(p).name for p in args.jsonl)}"
    plot_srw(stats, args.out, dpi=args.dpi, source=source)
    plot_time(stats, time_out, dpi=args.dpi, source=source)
    write_text_atomic(table, table_markdown(stats, title=f"Evaluation suite: {source}"))
    print(f"wrote {args.out}, {time_out} and {table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
