"""Every suite table under docs/results/ regenerates byte-identical from the committed records.

Each table names its records in its title (``from A.jsonl, B.jsonl``); this test reads them from
docs/results/, rebuilds the table with the function that wrote it (the eval's own writer or
``analysis/plot_suite.py``), and compares the text. A table edited by hand, or records changed
without their table, fails here. Regenerate with the command in the table's README section.
"""

import re
from pathlib import Path

import pytest

from tacman_drake.batch import store
from tacman_drake.batch.suite import latest_records, robust_table_markdown, summarize, table_markdown

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
TABLES = sorted(RESULTS.glob("*.md"))


def _records(names):
    records = []
    for name in names:
        path = RESULTS / name
        assert path.is_file(), f"the table's records {name} are not committed in docs/results/"
        records += store.read_jsonl(path, who="test")
    return latest_records(records)


def _regenerate(text: str) -> str:
    title = text.splitlines()[0].removeprefix("### ")
    m = re.fullmatch(r"Suite `robust`: from (.+)", title)
    if m:  # analysis/plot_suite.py --robust
        return robust_table_markdown(_records(m.group(1).split(", ")), title=title)
    m = re.fullmatch(r"Evaluation suite: \d+ episodes from (.+)", title)
    if m:  # analysis/plot_suite.py
        return table_markdown(summarize(_records(m.group(1).split(", "))), title=title)
    m = re.fullmatch(r"Suite `(\w+)`(?:, [^`]*)?, from `(.+)`", title)
    if m:  # tacman-drake eval's own table
        name = m.group(2)
        if m.group(1) == "robust":
            return robust_table_markdown(_records([name]), title=title)
        return table_markdown(_records([name]), title=title)
    raise AssertionError(f"no generator known for a table titled {title!r}")


def test_there_are_tables_to_check():
    assert len(TABLES) >= 5


@pytest.mark.parametrize("path", TABLES, ids=[p.name for p in TABLES])
def test_committed_table_regenerates_from_committed_records(path):
    text = path.read_text(encoding="utf-8")
    assert _regenerate(text) == text


def test_a_changed_record_changes_the_table(tmp_path):
    # the comparison can fail: one success turned into a failure changes the smoke table
    path = RESULTS / "eval_smoke_distributed.md"
    records = _records(["eval_smoke_distributed.jsonl"])
    title = path.read_text(encoding="utf-8").splitlines()[0].removeprefix("### ")
    records[0] = {**records[0], "success": False, "sr_w": 0.0}
    assert table_markdown(records, title=title) != path.read_text(encoding="utf-8")
