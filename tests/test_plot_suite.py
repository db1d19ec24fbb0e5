"""analysis/plot_suite.py on hand-written eval records: both figures and the table, partial files,
bad input."""

import json
from pathlib import Path

import pytest
from PIL import Image

from tacman_drake.batch.suite import episode_key

from scripts import load_script

SCRIPT = Path(__file__).resolve().parent.parent / "analysis" / "plot_suite.py"
ps = load_script(SCRIPT, "plot_suite")


def _rec(name, method, cat, sr, tts=None):
    return {"key": episode_key(name, method), "scenario": name, "method": method, "category": cat,
            "suite": "smoke", "seed": 0, "sr_w": sr, "success": tts is not None, "time_to_success_s": tts,
            "termination": "success" if tts is not None else "timeout", "sim_time_s": tts or 90.0}


ROWS = [
    _rec("p0", "tacman", "prismatic", 1.0, 20.0), _rec("p1", "tacman", "prismatic", 1.0, 30.0),
    _rec("p2", "tacman", "prismatic", 0.5),
    _rec("p0", "preplanned", "prismatic", 1.0, 8.0), _rec("p1", "preplanned", "prismatic", 0.2),
    _rec("r0", "tacman", "revolute", 1.0, 50.0), _rec("r1", "tacman", "revolute", 0.6),
    _rec("b0", "impedance", "PB-4", 0.25), _rec("b1", "impedance", "PB-4", 0.75),
]


def _write(path, rows, tail=""):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + tail)
    return path


def _png(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000, path
    with Image.open(path) as im:
        assert im.mode == "P"  # palette-reduced
        return im.size


def test_writes_both_figures_and_the_table(tmp_path, capsys):
    log = _write(tmp_path / "eval.jsonl", ROWS)
    srw, tim, md = tmp_path / "fig" / "srw.png", tmp_path / "fig" / "time.png", tmp_path / "fig" / "suite.md"
    assert ps.main([str(log), "--out", str(srw), "--time_out", str(tim), "--table", str(md)]) == 0
    assert str(srw) in capsys.readouterr().out
    _png(srw), _png(tim)
    text = md.read_text()
    lines = text.splitlines()
    assert "| method | prismatic | revolute | PB-4 |" in lines
    # prismatic/tacman: 1, 1, .5 → 83.3 ± 23.6 %; preplanned: 1, .2 → 60 ± 40 %; revolute: 1, .6 → 80 ± 20 %
    assert "| Tac-Man | 83.3 ± 23.6 (n=3) | 80.0 ± 20.0 (n=2) | — |" in lines
    assert "| pre-planned | 60.0 ± 40.0 (n=2) | — | — |" in lines
    assert "| impedance | — | — | 50.0 ± 25.0 (n=2) |" in lines
    assert "| FlowBot3D | not run: needs PartNet-Mobility and trained weights, unavailable offline |" in text
    assert "| prismatic | Tac-Man | 3 | 2/3 | 66.7 | 83.3 ± 23.6 | 25.0 ± 5.0 | 0 |" in lines
    assert "| PB-4 | impedance | 2 | 0/2 | 0.0 | 50.0 ± 25.0 | — | 0 |" in lines
    assert not list(tmp_path.rglob("*.tmp"))


def test_stats_the_figures_draw_from():
    stats = ps.summarize(ROWS)
    assert stats[("prismatic", "tacman")].times_to_success_s == (20.0, 30.0)
    assert stats[("prismatic", "preplanned")].failures == 1
    assert ps._tick("prismatic", ["tacman", "preplanned"], stats) == "prismatic\nn = 3/2"
    assert ps._tick("revolute", ["tacman", "preplanned"], stats) == "revolute\nn = 2"
    stats = ps.summarize(ROWS + [{**_rec("r2", "tacman", "revolute", None), "error": "RuntimeError: x"}])
    assert ps._tick("revolute", ["tacman"], stats) == "revolute\nn = 2\n+1 error"


def test_partial_file_and_defaults(tmp_path, capsys):
    # one category, one method, no success, a partial last line and a retried episode
    rows = [_rec("r0", "tacman", "revolute", 0.1), _rec("r0", "tacman", "revolute", 0.3),
            {**_rec("r1", "tacman", "revolute", None), "termination": "error", "error": "RuntimeError: x"}]
    log = _write(tmp_path / "part.jsonl", rows, tail='{"key": "r2", "sr')
    out = tmp_path / "srw.png"
    assert ps.main([str(log), "-o", str(out)]) == 0
    assert "partial last line" in capsys.readouterr().err
    _png(out), _png(tmp_path / "suite_time.png")  # default --time_out: beside --out
    text = (tmp_path / "srw.md").read_text()  # default --table: --out with .md
    assert "| Tac-Man | 30.0 ± 0.0 (n=1), 1 error |" in text
    assert "| revolute | Tac-Man | 1 | 0/1 | 0.0 | 30.0 ± 0.0 | — | 1 |" in text
    assert log.read_text().endswith('"sr')  # read, never repaired


def test_later_file_wins_and_bad_input_is_named(tmp_path):
    a = _write(tmp_path / "a.jsonl", [_rec("p0", "tacman", "prismatic", 0.2)])
    b = _write(tmp_path / "b.jsonl", [_rec("p0", "tacman", "prismatic", 1.0, 12.0)])
    (rec,) = ps.load([a, b])
    assert rec["sr_w"] == 1.0
    with pytest.raises(SystemExit, match="no such file: .*missing.jsonl"):
        ps.load([a, tmp_path / "missing.jsonl"])
    empty = tmp_path / "empty.jsonl"
    empty.write_text('{"no": "key"}\n')
    with pytest.raises(SystemExit, match="no eval records in .*empty.jsonl"):
        ps.load([empty])
