"""The JSONL result store of every batch: one record per line, appended in one fsynced write.

The file is the run's only output and its resume point: :func:`read_jsonl` tolerates (and with
``repair`` cuts off) the partial last line an interrupted write leaves, :func:`append_line` writes a
record as one line in one ``write`` (flushed, fsynced), :func:`lock` keeps two runs off one file.
:func:`write_jsonl` / :func:`write_json` rewrite a whole file atomically (a temporary file renamed
over it). Standard library (and numpy for JSON conversion, if present) only.
"""

import json
import os
import sys
from pathlib import Path
from typing import Callable, Optional

from tacman_drake.io import strict_json, write_text_atomic


class JobError(ValueError):
    """Bad input for a batch (file, backend, worker count); the message names what is wrong."""


def format_error(exc: BaseException) -> str:
    """``"RuntimeError: solver blew up"``: the ``error`` field of an error record."""
    return f"{type(exc).__name__}: {exc}"


def jsonable(x):
    """``json.dumps(default=...)``: numpy scalars and arrays as Python numbers and lists."""
    if hasattr(x, "tolist"):  # numpy arrays and scalars
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def dumps(record) -> str:
    """One record as one line of strict JSON: numpy values converted, NaN and ±inf as null."""
    return json.dumps(strict_json(record), default=jsonable, allow_nan=False)


# ---------------------------------------------------------------------------------------------
# The JSONL file


def read_jsonl(path, *, repair: bool = False, warn: Optional[Callable[[str], None]] = None,
               who: str = "tacman-drake") -> list:
    """The records (dicts with a ``key``) in a JSONL result file, in file order.

    A last line that is not valid JSON and has no newline is the trace of an interrupted write
    (each record is one write ending in its newline): it is ignored with a warning and, with
    ``repair``, cut off the file (a complete last line that only lacks its newline gets one).
    Other unparsable lines, or lines without a ``key``, are ignored with a warning. A missing
    file has no records.
    """
    warn = warn or (lambda msg: print(f"{who}: warning: {msg}", file=sys.stderr))
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    records, offset = [], 0
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    for number, line in enumerate(lines, start=1):
        start, offset = offset, offset + len(line) + 1
        if not line.strip():
            continue
        last = number == len(lines) and not data.endswith(b"\n")  # (a write ends with its newline)
        try:
            record = json.loads(line)
            if not isinstance(record, dict):
                raise ValueError
        except ValueError:
            if last:
                warn(f"{path}: ignored a partial last line ({len(line)} bytes, an interrupted write)"
                     + ("; removed it" if repair else ""))
                if repair:
                    os.truncate(path, start)
            else:
                warn(f"{path}:{number}: not a JSON record, ignored")
            continue
        if "key" not in record:
            warn(f"{path}:{number}: no 'key' (not a result record), ignored")
            continue
        records.append(record)
        if last and repair and not data.endswith(b"\n"):
            with open(path, "ab") as f:
                f.write(b"\n")
    return records


def append_line(fh, record: dict) -> None:
    """Appends ``record`` as one JSON line in one write, flushed and fsynced."""
    fh.write((dumps(record) + "\n").encode())
    fh.flush()
    os.fsync(fh.fileno())


def lock(fh, path, what: str = "run") -> None:
    """An exclusive, non-blocking lock on the open file ``fh``; JobError if another holds it."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no protection against two runs on one file
        return
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise JobError(f"{path}: another {what} is writing this file") from None


def write_jsonl(path, records) -> Path:
    """Rewrites ``path`` with ``records``, one per line, atomically."""
    return write_text_atomic(path, "".join(dumps(r) + "\n" for r in records))


def write_json(path, obj) -> Path:
    """Writes ``obj`` as indented strict JSON (NaN and ±inf as null), atomically."""
    return write_text_atomic(path, json.dumps(strict_json(obj), indent=1, default=jsonable,
                                              allow_nan=False) + "\n")
