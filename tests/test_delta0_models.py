"""analysis/delta0_models.py reads its records strictly: a second study of one model and block μ,
a malformed line or a missing field is an error naming the file and the line, never a silently
different table or a traceback (the committed table itself: tests/test_committed_tables.py)."""

import re
import shutil
from pathlib import Path

import pytest

from scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
DM = load_script(ROOT / "analysis" / "delta0_models.py", "delta0_models_script")


@pytest.fixture
def files(tmp_path):
    fem, station = tmp_path / "fem_slip.jsonl", tmp_path / "slip_station.jsonl"
    shutil.copy(RESULTS / "fem_slip.jsonl", fem)
    shutil.copy(RESULTS / "slip_station.jsonl", station)
    return fem, station


def test_the_committed_records_give_every_model_on_both_blocks(files):
    data = DM.load(*files)
    assert sorted(data) == [0.4, 0.8]
    assert all(set(row) == {"fem", "rigid pad", "distributed pad", "layer field"} for row in data.values())


def test_a_second_study_of_one_model_is_refused_naming_both_lines(files):
    fem, station = files
    first = station.read_text().splitlines()[0]
    with station.open("a") as f:
        f.write(first.replace('"forces": [4.0, 6.0, 8.0, 10.0, 12.0, 14.0]', '"forces": [4.0]') + "\n")
    with pytest.raises(ValueError, match=r"slip_station.jsonl:7: a second study of shear_model rigid, "
                                         r"marker_field rigid on block μ 0.4 \(the first on line 1\)"):
        DM.load(fem, station)


@pytest.mark.parametrize("line, says", [
    ('{"shear_model": "rigid"', "slip_station.jsonl:7: not a JSON record"),
    ('{"block_mu": 0.4}', "slip_station.jsonl:7: no field 'shear_model'"),
    ("[1, 2]", "slip_station.jsonl:7: not a JSON record (a list)"),
])
def test_a_bad_line_is_named_and_main_exits_1(files, tmp_path, capsys, line, says):
    fem, station = files
    with station.open("a") as f:
        f.write(line + "\n")
    with pytest.raises(ValueError, match=re.escape(says)):
        DM.load(fem, station)
    assert DM.main([str(fem), str(station), "--out", str(tmp_path / "t.md")]) == 1
    assert says in capsys.readouterr().err and not (tmp_path / "t.md").exists()
