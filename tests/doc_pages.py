"""The docs pages as tests read what they quote: a page's prose, one table row by its label."""

from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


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
