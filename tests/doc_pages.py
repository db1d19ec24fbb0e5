"""The docs pages as tests read what they quote: a page's prose, one table row by its label, the
fragments a page should hold, and the committed records (docs/results/) the figures come from."""

from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"
RESULTS = DOCS / "results"


def page_text(name: str) -> str:
    """docs/NAME with its whitespace collapsed (the pages wrap their prose at ~100 columns)."""
    return " ".join((DOCS / name).read_text(encoding="utf-8").split())


def table_cells(name: str, label: str) -> list:
    """The cells of docs/NAME's one table row whose first cell is ``label``, stripped (cell 0 is
    the label); fails unless exactly one row has it."""
    rows = [line for line in (DOCS / name).read_text(encoding="utf-8").splitlines()
            if line.startswith(f"| {label} |")]
    assert len(rows) == 1, f"docs/{name} should have one table row {label!r}, has {len(rows)}"
    return [cell.strip() for cell in rows[0].split("|")[1:-1]]


def missing_quotes(name: str, fragments) -> list:
    """The ``fragments`` that docs/NAME's prose (:func:`page_text`) does not contain, in order."""
    text = page_text(name)
    return [f for f in fragments if f not in text]


def committed_records(name: str) -> list:
    """The records of docs/results/NAME (JSONL); fails unless the file is committed there."""
    from tacman_drake.batch import store

    path = RESULTS / name
    assert path.is_file(), f"the quoted records {name} are not committed in docs/results/"
    return store.read_jsonl(path, who="test")


def records_by_scenario(name: str, row=None) -> dict:
    """docs/results/NAME's records by scenario (of one robust row, if given)."""
    return {r["scenario"]: r for r in committed_records(name) if row is None or r.get("row") == row}
