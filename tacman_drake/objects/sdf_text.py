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


def inertial_box(mass: float, com: tuple, dims: tuple, note: str, indent: str) -> str:
    """An ``<inertial>`` element of a solid box of ``mass`` (kg) and sides ``dims`` (m) centred at
    ``com`` (m, link frame), with a comment giving ``note`` and the inertia's derivation."""
    ixx, iyy, izz = box_inertia(mass, *dims)
    lx, ly, lz = dims
    return (
        f"{indent}<!-- {note}\n"
        f"{indent}     solid box m = {fmt(mass)} kg, "
        f"(lx, ly, lz) = ({fmt(lx)}, {fmt(ly)}, {fmt(lz)}) m:\n"
        f"{indent}     Ixx = m (ly^2 + lz^2) / 12 = {fmt(ixx)} kg m^2\n"
        f"{indent}     Iyy = m (lx^2 + lz^2) / 12 = {fmt(iyy)} kg m^2\n"
        f"{indent}     Izz = m (lx^2 + ly^2) / 12 = {fmt(izz)} kg m^2 -->\n"
        f"{indent}<inertial>\n"
        f"{indent}  <pose>{vec(*com)} 0 0 0</pose>\n"
        f"{indent}  <mass>{fmt(mass)}</mass>\n"
        f"{indent}  <inertia>\n"
        f"{indent}    <ixx>{fmt(ixx)}</ixx><iyy>{fmt(iyy)}</iyy><izz>{fmt(izz)}</izz>\n"
        f"{indent}    <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>\n"
        f"{indent}  </inertia>\n"
        f"{indent}</inertial>\n")


def box_visual(name: str, center: tuple, size: tuple, color: str, indent: str) -> str:
    """A ``<visual>`` box of sides ``size`` (m) centred at ``center`` (m, link frame), RGBA
    ``color``."""
    return (
        f"{indent}<visual name=\"{name}\">\n"
        f"{indent}  <pose>{vec(*center)} 0 0 0</pose>\n"
        f"{indent}  <geometry><box><size>{vec(*size)}</size></box></geometry>\n"
        f"{indent}  <material><diffuse>{color}</diffuse></material>\n"
        f"{indent}</visual>\n")
