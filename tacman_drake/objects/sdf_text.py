"""Deterministic SDFormat text helpers shared by the procedural object generators."""


def fmt(value: float) -> str:
    """Deterministic compact float formatting (12 significant digits)."""
    text = format(float(value), ".12g")
    return "0" if text in ("-0", "0") else text


def vec(*values: float) -> str:
    return " ".join(fmt(v) for v in values)


def box_inertia(mass: float, lx: float, ly: float, lz: float):
    """Solid box about its centroid: I = m/12 * (sum of the other two sides²).

    Ixx = m (ly² + lz²) / 12,  Iyy = m (lx² + lz²) / 12,
    Izz = m (lx² + ly²) / 12.  Always satisfies the triangle inequality.
    """
    return (mass * (ly ** 2 + lz ** 2) / 12.0,
            mass * (lx ** 2 + lz ** 2) / 12.0,
            mass * (lx ** 2 + ly ** 2) / 12.0)
