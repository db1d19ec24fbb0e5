"""The one table writer: markdown tables of batch records (``eval``, ``sweep``, experiments).

:func:`markdown_table` renders a header and rows of cells (``None`` and NaN as "—", ``|``
escaped), :func:`records_table` a column spec ``[(header, key or callable(record))]`` over
records, :func:`write_table` writes a table atomically. Standard library only.
"""

import math
from pathlib import Path
from typing import Optional, Sequence

from tacman_drake.io import write_text_atomic

MISSING = "—"
"""The cell of a value that is absent (None) or not a number."""


def cell(value, fmt: str = "{}") -> str:
    """One cell: ``fmt.format(value)``, :data:`MISSING` for None or NaN, ``|`` and newlines
    escaped."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return MISSING
    return str(fmt.format(value)).replace("|", "\\|").replace("\n", " ")


def markdown_table(header: Sequence[str], rows: Sequence[Sequence], *, align: Optional[str] = None,
                   title: Optional[str] = None, caption: Optional[str] = None) -> str:
    """``| h1 | h2 |`` / rule / one line per row. ``align``: one letter per column, ``l`` (``---``)
    or ``r`` (``---:``); default all left. Cells are passed through :func:`cell` unless they are
    strings already. ``title``: a ``### title`` line and a blank line first; ``caption``: a line
(and a blank line) before the table."""
    align = align or "l" * len(header)
    if len(align) != len(header):
        raise ValueError(f"align {align!r} has {len(align)} letters for {len(header)} columns")
    lines = [f"### {title}", ""] if title else []
    lines += [caption, ""] if caption else []
    lines.append("| " + " | ".join(cell(h) for h in header) + " |")
    lines.append("|" + "|".join("---:" if a == "r" else "---" for a in align) + "|")
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"row {list(row)!r} has {len(row)} cells for {len(header)} columns")
        lines.append("| " + " | ".join(c if isinstance(c, str) else cell(c) for c in row) + " |")
    return "\n".join(lines) + "\n"


def records_table(records, columns, *, align: Optional[str] = None, title: Optional[str] = None) -> str:
    """:func:`markdown_table` of ``records`` with ``columns`` = ``[(header, key or
    callable(record) -> value)]``."""
    rows = [[(key(r) if callable(key) else r.get(key)) for _, key in columns] for r in records]
    return markdown_table([h for h, _ in columns], rows, align=align, title=title)


def write_table(path, text: str) -> Path:
    """Writes a table (or any markdown) to ``path`` atomically."""
    return write_text_atomic(path, text)
