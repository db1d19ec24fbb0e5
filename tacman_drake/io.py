"""Files that are either whole or absent: every result, log, table and figure goes through here.

Standard library only (the analysis scripts import it without pydrake).
"""

import errno
import json
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


def check_output_path(path) -> Path:
    """``path`` as a Path, unless it plainly cannot be a file: IsADirectoryError (naming ``path``)
    when it is a directory, NotADirectoryError (naming the first ancestor that is a file) when its
    folder cannot be one, FileNotFoundError (naming it) when an ancestor is a dangling symbolic
    link. Writers check their paths with it before a long run, so such a path is reported at once,
    not after the run (permissions and a full disk are still found when the file is written)."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    for parent in path.parents:
        if parent.is_symlink() and not parent.exists():
            raise FileNotFoundError(errno.ENOENT, "a dangling symbolic link", str(parent))
        if parent.exists():
            if not parent.is_dir():
                raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(parent))
            break
    return path


def output_path_problem(*paths):
    """The first of ``paths`` (None ones skipped) that :func:`check_output_path` refuses, as a
    one-line message naming it (``"x: Is a directory"``), or None: for a script's argument check
    before a long run (``parser.error(problem)``)."""
    for path in paths:
        if path is not None:
            try:
                check_output_path(path)
            except OSError as e:
                return f"{e.filename}: {e.strerror}"
    return None


@contextmanager
def atomic_output(path) -> Iterator[Path]:
    """Yields a temporary path beside ``path``; it replaces ``path`` only if the block finishes.

    An interrupted or failing writer leaves the previous file (or none) and no temporary file.
    The result gets ordinary permissions (umask), not mkstemp's 0600.
    """
    path = check_output_path(path)  # (a directory's own name in the error, not the temporary's)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes_atomic(path, data: bytes) -> Path:
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path, text: str) -> Path:
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def save_png_atomic(fig, out, dpi: float, *, ramp=None) -> Path:
    """Saves a matplotlib figure as a 256-colour PNG (about a third of the RGBA PNG's size,
    visually the same) written whole or not at all.

    Palette: the 96 most frequent colours (flat areas stay exact), 96 fitted to the rest
    (anti-aliasing, markers) and, with ``ramp`` (N × 3 RGB in [0, 1], e.g. a colour map's
    samples), those N colours so that a colour bar stays smooth; without it the remaining
    entries are fitted too. Pillow comes with matplotlib and is imported here only.
    """
    import io

    from PIL import Image

    out = Path(out)
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png", facecolor="white")
    buf.seek(0)
    with Image.open(buf) as im:
        rgb = im.convert("RGB")
    ramp_rgb = [] if ramp is None else [int(round(255 * float(v))) for row in ramp for v in row[:3]]
    n_ramp = len(ramp_rgb) // 3
    n_fit = 256 - 96 - n_ramp
    counts = sorted(rgb.getcolors(maxcolors=rgb.width * rgb.height), key=lambda c: -c[0])
    frequent = [v for _, colour in counts[:96] for v in colour]
    fitted = rgb.quantize(n_fit, method=Image.Quantize.MAXCOVERAGE).getpalette()[:n_fit * 3]
    palette = Image.new("P", (1, 1))
    palette.putpalette(frequent + fitted + ramp_rgb)
    small = rgb.quantize(palette=palette, dither=Image.Dither.NONE)
    with atomic_output(out) as tmp:
        small.save(tmp, format="PNG", optimize=True)
    return out


def strict_json(x):
    """``x`` with every non-finite float (NaN, ±inf) as None and numpy values as Python ones."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: strict_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [strict_json(v) for v in x]
    if hasattr(x, "tolist"):  # numpy arrays and scalars
        return strict_json(x.tolist())
    return x


def json_line(record, *, compact: bool = False) -> str:
    """``record`` as one line of strict JSON (RFC 8259: no NaN or Infinity; non-finite is null)."""
    return json.dumps(strict_json(record), allow_nan=False, separators=(",", ":") if compact else None)
