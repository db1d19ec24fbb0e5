"""δ0 by pad model against the FEM pad: the slip test's ΔS/ΔN at slip for each model, beside the
continuum's, from committed records only (issue 21, "δ0 from the continuum").

Reads the FEM pad's fits (``diagrams/fem_slip_test.py --out fem_slip.jsonl``: its ``fit``
records, one per block μ) and the station's pads' studies (``diagrams/slip_test.py --jsonl
slip_station.jsonl``: one record per model and block μ — the rigid pad, the distributed pad,
the rigid pad read through the layer marker field), and writes one markdown table: per block μ,
the FEM pad's δ0 fit over all contact markers with its R², each model's δ0 with its R² and its
error against the FEM's, and the paper's δ0 = 1.5; with ``--figure``, a bar chart of the same.

    python analysis/delta0_models.py docs/results/fem_slip.jsonl docs/results/slip_station.jsonl \\
        --out docs/results/delta0_models.md --figure docs/figures/delta0_models.png

The table's title names both files, so ``tests/test_committed_tables.py`` regenerates it. Exit
status 0, or 1 with a message naming the file when a record is missing.
"""

import argparse
import json
import sys
from pathlib import Path

from tacman_drake.io import save_png_atomic, write_text_atomic

TITLE = "δ0 by pad model against the FEM pad: from "
PAPER_DELTA0 = 1.5  # the paper's δ0 (tacman_drake.studies.slip.PAPER_DELTA0; kept pydrake-free here)
MODELS = (("rigid", "rigid", "rigid pad"), ("distributed", "rigid", "distributed pad"),
          ("rigid", "layer", "layer field"))
"""(shear_model, marker_field, column header) of the station's models, in the table's order."""


def _lines(path: Path) -> list:
    """(line number, record) of every non-blank line; ValueError naming the file and the line."""
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    out = []
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if line.strip():
            try:
                record = json.loads(line)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}:{k}: not a JSON record ({e.msg})") from None
            if not isinstance(record, dict):
                raise ValueError(f"{path}:{k}: not a JSON record (a {type(record).__name__})")
            out.append((k, record))
    return out


def _field(path: Path, k: int, record: dict, name: str):
    try:
        return record[name]
    except KeyError:
        raise ValueError(f"{path}:{k}: no field {name!r}") from None


def load(fem_path, station_path) -> dict:
    """``{block μ: {"fem": (δ0, R²), model header: (δ0, R²)}}``: the FEM pad's fits and one slip
    study per model and block μ. ValueError naming the file (and line) when a record is missing
    or malformed, and when two studies of one model and μ are in the file (keep the one to show:
    a rerun with other forces would otherwise replace the table's silently)."""
    fem_path, station_path = Path(fem_path), Path(station_path)
    out = {}
    for k, r in _lines(fem_path):
        if r.get("kind") == "fit" and "delta0_fit" in r:
            out.setdefault(float(_field(fem_path, k, r, "plate_mu")), {})["fem"] = (
                _field(fem_path, k, r, "delta0_fit"), _field(fem_path, k, r, "r2"))
    if not out:
        raise ValueError(f"{fem_path}: no FEM fit record")
    studies = {}
    for k, r in _lines(station_path):
        key = (_field(station_path, k, r, "shear_model"), _field(station_path, k, r, "marker_field"),
               float(_field(station_path, k, r, "block_mu")))
        if key in studies:
            raise ValueError(f"{station_path}:{k}: a second study of shear_model {key[0]}, marker_field "
                             f"{key[1]} on block μ {key[2]:g} (the first on line {studies[key][0]}): "
                             "keep one")
        studies[key] = (k, r)
    for mu, row in out.items():
        for shear, field, header in MODELS:
            k, r = studies.get((shear, field, mu), (None, None))
            if r is None:
                raise ValueError(f"{station_path}: no slip study of the {header} on block μ {mu:g}")
            if "delta0_fit" not in r:
                raise ValueError(f"{station_path}:{k}: the {header}'s study on block μ {mu:g} has no "
                                 f"fit (failures: {r.get('failures')})")
            row[header] = (r["delta0_fit"], _field(station_path, k, r, "r2"))
    return out


def table(data: dict, title: str) -> str:
    headers = [h for _, _, h in MODELS]
    lines = [f"### {title}", "",
             "δ0 = ΔS/ΔN at slip, the fit δ^M = δ0·ΔN over every contact marker of every trial (R² in "
             "brackets); each model's error against the FEM pad's fit on the same block.", "",
             "| block μ | FEM pad | " + " | ".join(headers) + " | paper |",
             "|---|---|" + "---|" * len(headers) + "---|"]
    for mu in sorted(data):
        row = data[mu]
        fem = row["fem"][0]
        cells = [f"{row[h][0]:.3f} ({row[h][1]:.3f}), {100 * (row[h][0] / fem - 1):+.1f} %" for h in headers]
        lines.append(f"| {mu:g} | **{fem:.3f}** ({row['fem'][1]:.3f}) | " + " | ".join(cells)
                     + f" | {PAPER_DELTA0:g}, {100 * (PAPER_DELTA0 / fem - 1):+.1f} % |")
    return "\n".join(lines) + "\n"


def figure(data: dict, out) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = ["FEM pad"] + [h for _, _, h in MODELS]
    keys = ["fem"] + [h for _, _, h in MODELS]
    mus = sorted(data)
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    width = 0.8 / len(names)
    x = np.arange(len(mus))
    for k, (name, key) in enumerate(zip(names, keys)):
        values = [data[mu][key][0] for mu in mus]
        bars = ax.bar(x + (k - (len(names) - 1) / 2) * width, values, width, label=name,
                      color="0.35" if key == "fem" else None)
        ax.bar_label(bars, fmt="%.2f", fontsize=7, padding=1)
    ax.axhline(PAPER_DELTA0, color="k", ls=":", lw=1.2, label=f"paper's δ0 = {PAPER_DELTA0:g}")
    ax.set_xticks(x, [f"block μ {mu:g}" for mu in mus])
    ax.set_ylabel("ΔS/ΔN at slip (δ0 fit)")
    ax.set_title("δ0 by pad model against the FEM pad", fontsize=10)
    ax.legend(fontsize=7, ncol=3, loc="upper left")
    ax.set_ylim(0, 1.25 * max(v[0] for row in data.values() for v in row.values()))
    fig.tight_layout()
    save_png_atomic(fig, out, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("fem", type=Path, help="the FEM pad's records (diagrams/fem_slip_test.py --out)")
    parser.add_argument("station", type=Path,
                        help="the station's pads' records (diagrams/slip_test.py --jsonl)")
    parser.add_argument("--out", type=Path, required=True, help="the markdown table")
    parser.add_argument("--figure", type=Path, default=None, help="also draw the bar chart (PNG)")
    args = parser.parse_args(argv)
    try:
        data = load(args.fem, args.station)
    except ValueError as e:
        print(f"delta0_models.py: {e}", file=sys.stderr)
        return 1
    text = table(data, TITLE + f"{args.fem.name}, {args.station.name}")
    write_text_atomic(args.out, text)
    print(text, end="")
    if args.figure is not None:
        figure(data, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
