"""The segmented ("brush") gel pad's pure math: cell grid, layer stiffnesses, marker interpolation,
the layer's response, the static lattice, and Cattaneo–Mindlin partial slip. numpy only (no Drake).

The ``distributed`` shear model (``gripper.gel.shear_model``, :mod:`tacman_drake.gripper`) splits
the gel face into N × N cells. In the physics (the plant) each cell is a rigid body in its own
point contact — normal stiffness E·a_y·a_z/H, the Winkler column of the rigid pad's pressure field
p = E·d/H — hung from the finger's backing by prismatic y and z joints whose springs are the
layer's *foundation* shear stiffness under the cell. Friction acts on every cell separately, so
each cell sticks or slips on its own: the brush model of contact mechanics. The cells are not
coupled in the plant (SAP's cost grows steeply with the bodies in one tree, and coupling
constraints between cells of the arm's tree made a step 10–50× dearer); the layer's in-plane
coupling enters the *readout*: the markers show the elastic layer's surface displacement under the
forces the cells carry (:func:`layer_response_matrix`).

Stiffnesses from the layer's shear modulus G (Pa) and thickness H (m), cell pitch a_y × a_z (m):

- foundation, per cell and axis: k_f = G·a_y·a_z/H (N/m) — simple shear of the column of gel
  under the cell (the whole pad: G·A/H);
- coupling: a square lattice of central springs, k_e on the edges and k_d on the diagonals, has
  2-D moduli C11 = k_e + k_d, C12 = C66 = k_d (N/m); isotropy (C11 − C12 = 2·C66) needs
  k_e = 2·k_d, and a membrane of thickness h_m with shear modulus G has C66 = G·h_m:

      k_d = G·h_m,   k_e = 2·G·h_m   (N/m).

  A linear displacement profile through the bonded layer gives h_m = H/3 (exact in anti-plane
  shear at long wavelengths, G·q·coth(qH) ≈ G/H + G·H·q²/3); against the FEM pad (README "FEM
  cross-check") that spreads the shear too little (edge ring −27 %), while h_m = H, the whole
  layer as one plane membrane, lands within 20 % at the centre, edge ring and trailing corner —
  the near-incompressible gel (ν 0.45) carries in-plane strain deeper than a linear profile.
  ``gripper.gel.membrane_thickness`` (default None = H). (A central-spring lattice obeys the
  Cauchy relation C12 = C66: in-plane Poisson ratio 1/3.)

Markers sit between cell centres: bilinear weights over the cell-centre grid
(:func:`interpolation_matrix`), clamped to the outermost centres.
"""

from __future__ import annotations

import numpy as np


def cell_centres(width: float, length: float, n: int) -> np.ndarray:
    """(n², 2) rest (y, z) of the cell centres in S, m. Cell c = row·n + col (row along +z,
    col along +y), as the markers."""
    if int(n) < 1:
        raise ValueError(f"cells must be >= 1, got {n}")
    y = (np.arange(n) - (n - 1) / 2) * (width / n)
    z = (np.arange(n) - (n - 1) / 2) * (length / n)
    zz, yy = np.meshgrid(z, y, indexing="ij")
    return np.stack([yy.ravel(), zz.ravel()], axis=1)


def layer_stiffness(shear_modulus: float, thickness: float, width: float, length: float,
                    n: int, membrane_thickness: float | None = None) -> tuple[float, float, float]:
    """(k_f, k_e, k_d), N/m: a cell's foundation shear stiffness per axis, the edge and the
    diagonal coupling springs (module docstring). ``membrane_thickness`` h_m (m, default the
    layer's thickness H): k_d = G·h_m, k_e = 2·G·h_m."""
    h_m = thickness if membrane_thickness is None else membrane_thickness
    if not (shear_modulus > 0 and thickness > 0 and width > 0 and length > 0 and h_m > 0):
        raise ValueError("shear_modulus, thickness, membrane_thickness, width and length must be > 0")
    k_f = shear_modulus * (width / n) * (length / n) / thickness
    k_d = shear_modulus * h_m
    return float(k_f), float(2.0 * k_d), float(k_d)


def lattice_links(n: int) -> list[tuple[int, int, str]]:
    """Neighbour pairs (c1, c2, kind) of the n × n cell grid: kind "edge" (along y or z) or
    "diagonal" (both diagonals of every square of four cells)."""
    out = []
    for r in range(n):
        for c in range(n):
            k = r * n + c
            if c + 1 < n:
                out.append((k, k + 1, "edge"))
            if r + 1 < n:
                out.append((k, k + n, "edge"))
            if r + 1 < n and c + 1 < n:
                out.append((k, k + n + 1, "diagonal"))
                out.append((k + 1, k + n, "diagonal"))
    return out


def interpolation_matrix(width: float, length: float, n: int, points_yz: np.ndarray) -> np.ndarray:
    """(m, n²) bilinear weights: a point's displacement = W @ (cell displacements). Points beyond
    the outermost cell centres take the value of the nearest centre line (clamped). Rows sum to 1."""
    p = np.asarray(points_yz, dtype=float).reshape(-1, 2)
    W = np.zeros((len(p), n * n))
    if n == 1:
        W[:] = 1.0
        return W
    ay, az = width / n, length / n
    # Continuous cell-grid coordinates: 0 at the first centre, n − 1 at the last.
    gy = np.clip(p[:, 0] / ay + (n - 1) / 2, 0.0, n - 1)
    gz = np.clip(p[:, 1] / az + (n - 1) / 2, 0.0, n - 1)
    c0 = np.minimum(np.floor(gy).astype(int), n - 2)
    r0 = np.minimum(np.floor(gz).astype(int), n - 2)
    fy, fz = gy - c0, gz - r0
    rows = np.arange(len(p))
    for dr, dc, w in ((0, 0, (1 - fz) * (1 - fy)), (0, 1, (1 - fz) * fy),
                      (1, 0, fz * (1 - fy)), (1, 1, fz * fy)):
        np.add.at(W, (rows, (r0 + dr) * n + c0 + dc), w)
    return W


def lattice_stiffness_matrix(width: float, length: float, n: int, k_f: float, k_e: float,
                             k_d: float) -> np.ndarray:
    """(2n², 2n²) small-displacement stiffness of the cell lattice, unknowns (u_y, u_z) per cell
    (index 2c, 2c + 1), N/m: the foundation on every cell plus each link's central spring
    k·(e eᵀ) along its rest direction e."""
    K = np.zeros((2 * n * n, 2 * n * n))
    K[np.arange(2 * n * n), np.arange(2 * n * n)] = k_f
    centres = cell_centres(width, length, n)
    for a, b, kind in lattice_links(n):
        d = centres[b] - centres[a]
        e = d / np.linalg.norm(d)
        k = k_e if kind == "edge" else k_d
        block = k * np.outer(e, e)
        ia, ib = slice(2 * a, 2 * a + 2), slice(2 * b, 2 * b + 2)
        K[ia, ia] += block
        K[ib, ib] += block
        K[ia, ib] -= block
        K[ib, ia] -= block
    return K


def stuck_patch_field(K: np.ndarray, stuck: np.ndarray, force_yz) -> np.ndarray:
    """Static cell displacements (n², 2), m, when the cells in the mask ``stuck`` move together
    as one rigid translation (a plate that sticks to them) carrying the total force ``force_yz``
    (N) and the rest are free (no contact). Solves K u = f with the stuck cells tied."""
    stuck = np.asarray(stuck, bool)
    m = len(stuck)
    # Unknowns: 2 for the common plate translation, 2 per free cell.
    free = np.nonzero(~stuck)[0]
    T = np.zeros((2 * m, 2 + 2 * len(free)))
    for c in np.nonzero(stuck)[0]:
        T[2 * c, 0] = T[2 * c + 1, 1] = 1.0
    for j, c in enumerate(free):
        T[2 * c, 2 + 2 * j] = T[2 * c + 1, 3 + 2 * j] = 1.0
    f = np.zeros(T.shape[1])
    f[:2] = force_yz
    x = np.linalg.solve(T.T @ K @ T, f)
    return (T @ x).reshape(m, 2)


def cattaneo_mindlin_stick_ratio(Q, P: float, mu: float):
    """Stick-zone radius over contact radius, c/a = (1 − Q/(μP))^(1/3), for a tangential load Q
    under normal load P (Cattaneo 1938, Mindlin 1949; Hertzian contact). 0 at and beyond
    gross slip (Q ≥ μP)."""
    q = np.clip(np.asarray(Q, dtype=float) / (mu * P), 0.0, 1.0)
    return np.cbrt(1.0 - q)


def stick_fraction_of_area(ratio) -> np.ndarray:
    """Stick *area* fraction (c/a)² for a circular contact."""
    return np.asarray(ratio, dtype=float) ** 2


def layer_response_matrix(width: float, length: float, n: int, shear_modulus: float,
                          thickness: float, points_yz: np.ndarray,
                          membrane_thickness: float | None = None) -> np.ndarray:
    """(2m, 2n²) map from the cells' physical displacements to the layer's surface displacement
    at m points, both flattened (y, z) per point / cell: M = (W ⊗ I₂)·K⁻¹·k_f.

    Each cell's displacement u_c, times its foundation stiffness k_f, is the tangential force its
    contact applies (at rest, the PD shear joints carry it all); K⁻¹ spreads those forces through
    the coupled layer (:func:`lattice_stiffness_matrix`) and W interpolates to the points. A
    uniform shift of every cell maps to the same shift (K·1 = k_f·1)."""
    k_f, k_e, k_d = layer_stiffness(shear_modulus, thickness, width, length, n, membrane_thickness)
    K = lattice_stiffness_matrix(width, length, n, k_f, k_e, k_d)
    W = interpolation_matrix(width, length, n, points_yz)
    return np.kron(W, np.eye(2)) @ (np.linalg.inv(K) * k_f)
