"""Episode logs on disk (``.npz`` from :class:`tacman_drake.evaluation.EpisodeLog`), read without pydrake.

The one reader of the format whose keys :data:`tacman_drake.schema.LOG_KEYS` defines:
:func:`load_log` checks keys, shapes and the JSON ``meta`` and returns plain arrays;
:func:`runs` finds contiguous stretches (e.g. of a controller stage). numpy only.
"""

import json
import zipfile
from pathlib import Path

import numpy as np

from tacman_drake.schema import LOG_KEYS

NO_STAGE = -1
"""``stage`` of a sample with no controller stage (a baseline's, or a NaN in the file)."""

SERIES_KEYS = LOG_KEYS  # the log's time series (tacman_drake.schema)
CONSTANT_KEYS = ("markers_rest", "bounds", "meta")
REQUIRED_KEYS = SERIES_KEYS + CONSTANT_KEYS


class EpisodeLogError(ValueError):
    """A file that is not a usable episode log; the message names the file and the problem."""


def load_log(path) -> dict:
    """Reads and checks an episode log: a dict of its arrays (``meta`` parsed from JSON, ``stage``
    and ``cycles`` as ints, NaN → -1). EpisodeLogError names the file and what is wrong with it."""
    path = Path(path)
    if not path.exists():
        raise EpisodeLogError(f"{path}: no such file")
    if not path.is_file():
        raise EpisodeLogError(f"{path}: not a file")
    try:
        with open(path, "rb") as f:
            head = f.read(4)
    except OSError as e:
        raise EpisodeLogError(f"{path}: cannot read: {e}")
    if head[:2] != b"PK":
        what = "a single .npy array" if head == b"\x93NUM" else "not a zip/.npz archive"
        raise EpisodeLogError(f"{path}: not an episode log ({what}; expected the .npz written by "
                         "EpisodeLog.save)")
    try:
        npz = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise EpisodeLogError(f"{path}: not an episode log (cannot be read as .npz: {e})")
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise EpisodeLogError(f"{path}: not an episode log (a single .npy array, not an .npz archive)")
    with npz:
        missing = [k for k in REQUIRED_KEYS if k not in npz.files]
        if missing:
            raise EpisodeLogError(f"{path}: not an episode log: missing key(s) {', '.join(missing)}"
                             f" (found: {', '.join(sorted(npz.files)) or 'none'})")
        try:
            log = {k: npz[k] for k in REQUIRED_KEYS}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
            raise EpisodeLogError(f"{path}: not an episode log (unreadable array: {e})")

    try:
        log["meta"] = json.loads(str(log["meta"])) if log["meta"].size else {}
    except json.JSONDecodeError as e:
        raise EpisodeLogError(f"{path}: 'meta' is not JSON text: {e}")
    if not isinstance(log["meta"], dict):
        raise EpisodeLogError(f"{path}: 'meta' is not a JSON object")

    T = log["t"].shape[0] if log["t"].ndim == 1 else -1
    if T == 0:
        raise EpisodeLogError(f"{path}: empty episode log (0 samples)")
    n = log["markers_rest"].shape[0] if log["markers_rest"].ndim == 2 else -1
    expected = {"t": (T,), "q_object": (T,), "stage": (T,), "cycles": (T,), "grasp_force": (T,),
                "constraints": (T, 6), "X_WG_command": (T, 4, 4), "X_WG_measured": (T, 4, 4),
                "markers_left": (T, n, 3), "markers_right": (T, n, 3), "markers_rest": (n, 3),
                "bounds": (4,)}
    bad = [f"{k} has shape {log[k].shape}, expected {tuple('?' if d < 0 else d for d in s)}"
           for k, s in expected.items() if log[k].shape != s or min(s, default=0) < 0]
    if bad:
        raise EpisodeLogError(f"{path}: not a consistent episode log: " + "; ".join(bad))
    for k in expected:
        log[k] = np.asarray(log[k], dtype=float)
    log["stage"] = np.where(np.isfinite(log["stage"]), log["stage"], NO_STAGE).astype(int)
    log["cycles"] = np.where(np.isfinite(log["cycles"]), log["cycles"], -1).astype(int)
    return log


def runs(mask: np.ndarray):
    """(start, stop) index pairs (stop exclusive) of the contiguous True runs of mask."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(int)))
    return list(zip(d[::2], d[1::2]))
