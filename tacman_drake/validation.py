"""Parameter checks whose messages name the scenario field (``gripper.gel.mu must be …``).

One family for the whole package: the parameter dataclasses call these from their ``validate``
(or ``__post_init__``) with the field's dotted scenario name, so a bad value in a YAML file is
reported by the name a user wrote.
"""

import math
from numbers import Integral, Real


def check_real(name: str, value: object) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a finite real number (a bool
    is not a number here; numpy scalars are)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def check_positive(name: str, value: object) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, Real) or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def check_nonnegative(name: str, value: object) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a finite number ≥ 0."""
    if check_real(name, value) < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return float(value)


def check_int(name: str, value: object, lo: int, hi: int | None = None) -> int:
    """``value`` as an int; ValueError naming ``name`` unless it is an integer in [lo, hi]
    (``hi`` None: no upper bound)."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        rng = f"in [{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise ValueError(f"{name} must be {rng}, got {value!r}")
    return int(value)


def check_positive_fields(obj, prefix: str, names) -> None:
    """:func:`check_positive` on each field ``name`` of ``obj``, named ``prefix + name``."""
    for name in names:
        check_positive(prefix + name, getattr(obj, name))
