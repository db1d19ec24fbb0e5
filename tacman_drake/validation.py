"""Parameter checks whose messages name the scenario field (``gripper.gel.mu must be …``)."""

import math


def check_positive(obj, prefix: str, names) -> None:
    """Raises ValueError naming ``prefix + name`` for the first field of ``obj`` that is not a
    finite number > 0."""
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{prefix}{name} must be a positive number, got {value!r}")
