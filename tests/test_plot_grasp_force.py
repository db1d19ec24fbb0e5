"""analysis/plot_grasp_force.py on hand-written sweep records."""

import json
from pathlib import Path

import pytest

from scripts import load_script

SCRIPT = Path(__file__).resolve().parent.parent / "analysis" / "plot_grasp_force.py"
pgf = load_script(SCRIPT, "plot_grasp_force")


def _record(scenario, force, success, cycles):
    return {"scenario": scenario, "cell": {"grasp.force": force}, "success": success, "cycles": cycles,
            "time_to_success_s": 20.0 if success else None, "sim_time_s": 20.0 if success else 90.0,
            "initial_contact": {"dN_max_mm": force / 16}, "max_dN_mm": force / 14,
            "max_slip_mm": 0.3, "termination": "success" if success else "stalled"}


def test_plots_and_tables_a_sweep(tmp_path):
    log = tmp_path / "gf.jsonl"
    rows = [_record("door", f, f in (12, 16), c) for f, c in ((4, 80), (12, 50), (16, 46), (24, 3))]
    log.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "gf.png"
    assert pgf.main([str(log), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    md = out.with_suffix(".md").read_text()
    assert md.count("| door |") == 4
    assert "| door | 24 | 1.500 |" in md and "| no |" in md


def test_later_line_for_a_cell_wins(tmp_path):
    log = tmp_path / "gf.jsonl"
    log.write_text(json.dumps(_record("door", 8, False, 1)) + "\n"
                   + json.dumps(_record("door", 8, True, 9)) + "\n")
    (recs,) = pgf.load([log]).values()
    assert len(recs) == 1 and recs[0]["success"] and recs[0]["cycles"] == 9


def test_bad_input_names_the_file_and_line(tmp_path):
    log = tmp_path / "gf.jsonl"
    log.write_text(json.dumps(_record("door", 8, True, 1)) + "\n{\"scenario\": \"door\"}\n")
    with pytest.raises(SystemExit, match="gf.jsonl:2"):
        pgf.load([log])
    with pytest.raises(SystemExit, match="no such file"):
        pgf.load([tmp_path / "missing.jsonl"])
