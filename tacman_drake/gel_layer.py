"""The elastic layer's marker field on the rigid pad: the gel's surface displacement from the
simulated contact, through the bonded layer's influence functions. numpy/scipy (scikit-fem for
the influence functions, computed once per gel geometry), no Drake.

The rigid pad (``gripper.gel.shear_model: rigid``) decides stick and slip in the plant: one pad
body on compliant y/z/twist joints, in hydroelastic contact. It shows every marker sheared by the
same rigid translation and twist, and ΔN = the contact's penetration under the marker (a
Winkler column). ``gripper.gel.marker_field: layer`` reads the same physics through the layer:

- **Influence functions.** The gel is a bonded linear-elastic block (``width`` × ``length`` ×
  ``thickness``, Young's modulus E = ``hydroelastic_modulus``, Poisson's ratio
  ``poissons_ratio``; back face fixed), discretised like the FEM cross-check's pad
  (scikit-fem's linear elasticity on a structured mesh of trilinear hexahedra: mirror-symmetric,
  unlike a split into tetrahedra) at the grid's pitch, ``thickness``/4 through the layer.
  A traction on the face is represented by bilinear hat functions on the marker-pitch grid of
  the face, the marker grid extended to the pad's edges (``nodes`` × ``nodes``; a node's
  "force" is the traction's integral against its hat). :func:`influence_matrix` gives the
  surface displacement at every grid node for a unit force at every node and direction
  (m/N, scaling as 1/E): ``C[3i + a, 3j + b]`` is u_a at node i for f_b at node j, a, b ∈
  (x, y, z) of the sensor frame S.
- **The contact problem** (:func:`solve_contact`). Nodes where the simulated contact surface
  reaches the gel (its penetration d_i > 0) are in contact. Their normal displacement has the
  contact's shape, the penetration profile scaled so that the layer carries the contact's
  simulated normal force (the rigid pad's hydroelastic layer is a third as stiff as the bonded
  layer, so its penetration is three times the layer's); their tangential displacement is one rigid motion
  (δ, θ) of the stuck contact — the handle does not move over a stuck gel surface — and the
  tangential forces carry the pad's simulated shear force F = k_s·u and twist torque τ = k_θ·θ
  (its joints' springs, what the contact transmits). Where a node's tangential force would
  exceed its Coulomb limit μ·p_i·a_i — the simulated hydroelastic pressure under it, so the
  layer slips where the plant's contact can hold no more — it slips at that limit, along the
  force (an active-set iteration, as Kalker's); a node pulled (normal force < 0) leaves the
  contact.
- **Markers** are the grid's inner nodes: p_SM = rest + the layer's displacement there, for
  every marker, in or out of the contact (the shear falls off outside the contact, the
  near-incompressible layer bulges beside an indenter and flows outward under it).

Everything the markers show follows from simulated contact quantities (penetration, pressure,
the pad's shear and twist); nothing is pinned to the handle.
"""

from __future__ import annotations

import functools
import hashlib
import os
import warnings
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class LayerGeometry:
    """The bonded gel block and its face grid (all lengths m, modulus Pa)."""

    width: float
    """Pad size along S y, m."""
    length: float
    """Pad size along S z, m."""
    thickness: float
    """Layer thickness H along S x (the back face at x = H is bonded), m."""
    pitch: float
    """Grid pitch on the face (the marker pitch), m; the grid spans the pad."""
    poissons_ratio: float
    """Poisson's ratio ν of the gel."""
    refine: int = 1
    """FEM cells per grid pitch on the face."""
    layers: int = 4
    """FEM cells through the thickness."""

    def nodes(self) -> tuple[int, int]:
        """(n_y, n_z) grid nodes per side: the pad's extent in pitches, + 1."""
        ny, nz = round(self.width / self.pitch), round(self.length / self.pitch)
        if not (np.isclose(ny * self.pitch, self.width) and np.isclose(nz * self.pitch, self.length)):
            raise ValueError(f"the pad ({self.width} × {self.length} m) is not a whole number of "
                             f"marker pitches ({self.pitch} m): the layer field needs it")
        return ny + 1, nz + 1

    def grid(self) -> np.ndarray:
        """(n_y·n_z, 2) (y, z) of the grid nodes, m; node i = row·n_y + col (row along z), as the
        markers."""
        ny, nz = self.nodes()
        y = np.linspace(-self.width / 2, self.width / 2, ny)
        z = np.linspace(-self.length / 2, self.length / 2, nz)
        zz, yy = np.meshgrid(z, y, indexing="ij")
        return np.stack([yy.ravel(), zz.ravel()], axis=1)


def cache_dir() -> Path:
    """Where computed influence functions are kept between runs: ``$TACMAN_DRAKE_CACHE``, or
    ``~/.cache/tacman_drake``."""
    return Path(os.environ.get("TACMAN_DRAKE_CACHE") or Path.home() / ".cache" / "tacman_drake")


@functools.lru_cache(maxsize=8)
def _unit_influence(geometry: LayerGeometry) -> np.ndarray:
    """C·E for E = 1 Pa: (3m, 3m) m·Pa/N over the m grid nodes (:func:`influence_matrix`), from the
    on-disk cache when an earlier run computed it (the same numbers: the computation is
    deterministic), else computed and cached (best effort: an unwritable cache is skipped)."""
    import skfem

    key = hashlib.sha256(f"{geometry!r} skfem {skfem.__version__} hex1 v2".encode()).hexdigest()[:16]
    path = cache_dir() / f"gel_layer_{key}.npy"
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        pass
    C = _compute_unit_influence(geometry)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            np.save(f, C, allow_pickle=False)
        os.replace(tmp, path)
    except OSError:
        pass
    return C


def _compute_unit_influence(geometry: LayerGeometry) -> np.ndarray:
    import scipy.sparse.linalg as spla
    from skfem import Basis, ElementHex1, ElementVector, MeshHex, asm
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    ny, nz = geometry.nodes()
    r = int(geometry.refine)
    xs = np.linspace(0.0, geometry.thickness, int(geometry.layers) + 1)
    ys = np.linspace(-geometry.width / 2, geometry.width / 2, (ny - 1) * r + 1)
    zs = np.linspace(-geometry.length / 2, geometry.length / 2, (nz - 1) * r + 1)
    m = MeshHex.init_tensor(xs, ys, zs)  # x: S x, the inward normal (front face x = 0)
    vertices = m.p.T
    basis = Basis(m, ElementVector(ElementHex1()))
    K = asm(linear_elasticity(*lame_parameters(1.0, geometry.poissons_ratio)), basis).tocsc()
    nv = len(vertices)
    back = np.flatnonzero(np.isclose(vertices[:, 0], geometry.thickness))
    front = np.flatnonzero(np.isclose(vertices[:, 0], 0.0))
    # Vector nodal dofs in scikit-fem are interleaved per vertex: dof 3v + a is u_a at vertex v.
    free = np.setdiff1d(np.arange(3 * nv), (3 * back[:, None] + np.arange(3)).ravel())
    solve = spla.splu(K[free][:, free]).solve
    # The front face's vertices and their lumped areas; each grid node's hat function on them.
    yz = vertices[front][:, 1:]
    hy, hz = geometry.width / ((ny - 1) * r), geometry.length / ((nz - 1) * r)
    edge_y = np.isclose(np.abs(yz[:, 0]), geometry.width / 2)
    edge_z = np.isclose(np.abs(yz[:, 1]), geometry.length / 2)
    area = hy * hz * np.where(edge_y, 0.5, 1.0) * np.where(edge_z, 0.5, 1.0)
    grid = geometry.grid()
    hat = (np.clip(1 - np.abs(yz[:, None, 0] - grid[None, :, 0]) / geometry.pitch, 0, None)
           * np.clip(1 - np.abs(yz[:, None, 1] - grid[None, :, 1]) / geometry.pitch, 0, None))
    load = hat * area[:, None]
    load /= load.sum(axis=0, keepdims=True)  # a node's unit force: its hat, normalised to 1 N
    at_node = np.array([front[np.argmin(np.sum((yz - g) ** 2, axis=1))] for g in grid])
    n = len(grid)
    F = np.zeros((3 * nv, 3 * n))
    for a in range(3):
        F[(3 * front + a)[:, None], 3 * np.arange(n)[None, :] + a] = load  # (front vertices, nodes)
    U = np.zeros((3 * nv, 3 * n))
    U[free] = solve(F[free])
    return U[(3 * at_node[:, None] + np.arange(3)).ravel()]


def influence_matrix(geometry: LayerGeometry, youngs_modulus: float) -> np.ndarray:
    """(3m, 3m) surface compliance over the m grid nodes, m/N (module docstring): a fresh copy."""
    if not youngs_modulus > 0:
        raise ValueError(f"youngs_modulus must be > 0 Pa, got {youngs_modulus}")
    return _unit_influence(geometry) / float(youngs_modulus)


@dataclass
class ContactSolution:
    """The layer's state under one contact (:func:`solve_contact`)."""

    force: np.ndarray
    """(m, 3) force of each grid node on the gel, N (x: normal, pressing in > 0; y, z)."""
    compliance: np.ndarray
    """The influence matrix C it was solved with (m/N)."""
    contact: np.ndarray
    """(m,) bool: the node is in contact."""
    slipping: np.ndarray
    """(m,) bool: a contact node whose tangential force is at its Coulomb limit."""
    rigid: np.ndarray
    """(δ_y, δ_z, θ): the stuck contact's rigid motion, m, m, rad."""
    iterations: int

    @property
    def displacement(self) -> np.ndarray:
        """(m, 3) surface displacement of every grid node, m."""
        return self.displacement_at(np.arange(len(self.force)))

    def displacement_at(self, nodes: np.ndarray) -> np.ndarray:
        """(k, 3) surface displacement of grid ``nodes``, m: only the contact's forces act."""
        loaded = np.flatnonzero(np.any(self.force != 0.0, axis=1))
        rows = (3 * np.asarray(nodes)[:, None] + np.arange(3)).ravel()
        cols = (3 * loaded[:, None] + np.arange(3)).ravel()
        return (self.compliance[np.ix_(rows, cols)] @ self.force[loaded].ravel()).reshape(-1, 3)

    @property
    def stuck_fraction(self) -> float:
        """Stuck contact nodes / contact nodes (1 with no contact)."""
        n = int(self.contact.sum())
        return 1.0 if n == 0 else float((self.contact & ~self.slipping).sum()) / n


def solve_contact(C: np.ndarray, grid: np.ndarray, depth: np.ndarray, mu: np.ndarray,
                  normal_force: float, force_t: np.ndarray, torque: float,
                  max_iterations: int = 60, tolerance: float = 1e-4) -> ContactSolution:
    """The layer under a contact (module docstring).

    ``C``: :func:`influence_matrix` (3m, 3m); ``grid``: (m, 2) node (y, z), m; ``depth``: (m,)
    the contact's penetration at each node, m (≤ 0: not in contact); ``mu``: (m,) the contact's
    friction coefficient at each node; ``normal_force``: the normal force the contact carries, N;
    ``force_t``: (F_y, F_z) its shear force, N; ``torque``: its twist about S x through the face
    centre, N·m. The layer's surface takes the contact's shape (the penetration profile, scaled
    so that the layer carries ``normal_force``), its stuck part one rigid
    tangential motion, and a node whose tangential force would pass μ times its normal force
    slips at that limit, along the force (iterated to ``tolerance``, N).
    """
    m = len(grid)
    depth = np.asarray(depth, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (m,))
    contact = depth > 0
    slipping = np.zeros(m, dtype=bool)
    slip_force = np.zeros((m, 2))  # a slipping node's tangential force: μ·f_x along its slip
    f = np.zeros((m, 3))
    rigid = np.zeros(3)
    it = 0
    for it in range(1, max_iterations + 1):
        if not contact.any():
            break
        f, rigid = _solve_active(C, grid, depth, normal_force, force_t, torque, contact, slipping,
                                 slip_force)
        ft = f[:, 1:]
        ft_norm = np.linalg.norm(ft, axis=1)
        pulled = contact & (f[:, 0] < 0)
        if pulled.any():
            contact &= ~pulled  # a node pulled off the gel leaves the contact
            slipping &= contact
            slip_force[~contact] = 0.0
            continue
        over = contact & ~slipping & (ft_norm > mu * f[:, 0] * (1 + 1e-9))
        if over.any():  # stuck nodes past their limit slip, along their force
            slipping |= over
            slip_force[over] = (mu[over] * f[over, 0] / ft_norm[over] * ft[over].T).T
            continue
        # The slipping nodes' forces, re-sized to μ·f_x (f_x moved with them).
        size = np.linalg.norm(slip_force, axis=1)
        target = mu * f[:, 0]
        change = np.abs(target - size)[slipping]
        if change.size and change.max() > tolerance:
            scale = np.divide(target, size, out=np.zeros(m), where=size > 0)
            slip_force[slipping] = (slip_force[slipping].T * scale[slipping]).T
            continue
        break
    if not contact.any():
        f = np.zeros((m, 3))
    return ContactSolution(f, C, contact, slipping, rigid, it)


def _solve_active(C, grid, depth, normal_force, force_t, torque, contact, slipping, slip_force):
    """One linear solve for a given contact and slip set: unknowns f_x (contact nodes), f_y, f_z
    (stuck contact nodes), δ_y, δ_z, θ and the scale s of the contact's shape (u_x = s·depth);
    the slipping nodes' tangential forces are given (``slip_force``).

    The matrix without s depends on the two sets alone: its factorisation is reused while they
    stay (a held grasp); s follows from Σ f_x = N by one more solve (a bordered system)."""
    m = len(grid)
    c = np.flatnonzero(contact)
    s = np.flatnonzero(contact & ~slipping)
    p = np.flatnonzero(slipping)
    nc, ns = len(c), len(s)
    key = (_cache_id(C), contact.tobytes(), slipping.tobytes())
    lu = _LU_CACHE.get(key)
    if lu is None:
        lu = _factor(C, grid, c, s)
        if len(_LU_CACHE) >= _LU_CACHE_SIZE:
            _LU_CACHE.pop(next(iter(_LU_CACHE)))
        _LU_CACHE[key] = lu
    factors, cols, keep = lu
    nf = len(cols)
    fixed = np.zeros((m, 3))
    fixed[p, 1:] = slip_force[p]
    b = np.zeros(nf + 3)
    if p.size:  # the slipping nodes' given forces, moved to the right-hand side
        b[:nf] = -(C[np.ix_(cols, 3 * p + 1)] @ slip_force[p, 0]
                   + C[np.ix_(cols, 3 * p + 2)] @ slip_force[p, 1])
    fp = slip_force[p]
    b[nf:] = (force_t[0] - fp[:, 0].sum(), force_t[1] - fp[:, 1].sum(),
              torque - np.sum(grid[p, 0] * fp[:, 1] - grid[p, 1] * fp[:, 0]))
    d = np.zeros(nf + 3)
    d[:nc] = depth[c]  # the contact's shape, on the normal rows
    x_b, x_d = np.zeros(nf + 3), np.zeros(nf + 3)
    x_b[keep], x_d[keep] = _lu_solve(factors, np.stack([b[keep], d[keep]], axis=1)).T
    denominator = x_d[:nc].sum()
    scale = (normal_force - x_b[:nc].sum()) / denominator if denominator > 0 else 0.0
    x = x_b + scale * x_d
    f = fixed
    f[c, 0] = x[:nc]
    f[s, 1] = x[nc:nc + ns]
    f[s, 2] = x[nc + ns:nf]
    return f, x[nf:nf + 3]


_LU_CACHE: dict = {}
_LU_CACHE_SIZE = 32
_LIVE: set = set()  # ids of the influence matrices whose factorisations the cache holds


def _cache_id(C: np.ndarray) -> int:
    """``id(C)``, with its factorisations dropped when C is freed (so a new array at the same
    address never finds the old matrix's factors)."""
    key = id(C)
    if key not in _LIVE:
        _LIVE.add(key)
        weakref.finalize(C, _forget, key)
    return key


def _forget(key: int) -> None:
    _LIVE.discard(key)
    for k in [k for k in _LU_CACHE if k[0] == key]:
        del _LU_CACHE[k]


def _factor(C, grid, c, s):
    """The factorised matrix of :func:`_solve_active`'s system (without the shape's scale) for
    contact nodes ``c`` and stuck nodes ``s``: (factors, the force unknowns' dofs, the unknowns
    kept)."""
    import scipy.linalg as sla

    nc, ns = len(c), len(s)
    # Unknown force columns: x at contact nodes, y and z at stuck ones; the same dofs' displacement rows.
    cols = np.concatenate([3 * c, 3 * s + 1, 3 * s + 2])
    nf = len(cols)
    A = np.zeros((nf + 3, nf + 3))
    A[:nf, :nf] = C[np.ix_(cols, cols)]
    # Tangential rows of stuck nodes: u_t − δ − θ·(−z, y) = 0.
    ry, rz = grid[s, 0], grid[s, 1]
    iy, iz = nc + np.arange(ns), nc + ns + np.arange(ns)
    A[iy, nf], A[iz, nf + 1] = -1.0, -1.0
    A[iy, nf + 2], A[iz, nf + 2] = rz, -ry
    # Equilibrium: Σ f_t = F, Σ (y f_z − z f_y) = τ.
    A[nf, nc:nc + ns] = 1.0
    A[nf + 1, nc + ns:nf] = 1.0
    A[nf + 2, nc:nc + ns], A[nf + 2, nc + ns:nf] = -rz, ry
    # Gross slip (no stuck node): the shear force and torque are what friction gives, not unknowns.
    keep = np.arange(nf + 3) if ns else np.arange(nc)
    A = A[np.ix_(keep, keep)]
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", sla.LinAlgWarning)  # singular: detected below
        lu, piv = sla.lu_factor(A, check_finite=False)
    if not np.all(np.isfinite(lu)) or np.any(np.abs(np.diag(lu)) < 1e-12 * np.abs(lu).max()):
        return ("lstsq", A), cols, keep  # singular: a contact too small to fix a twist
    return ("lu", (lu, piv)), cols, keep


def _lu_solve(factors, b):
    import scipy.linalg as sla

    kind, data = factors
    if kind == "lu":
        return sla.lu_solve(data, b, check_finite=False)
    return np.linalg.lstsq(data, b, rcond=None)[0]


_BLAS_LIMIT = None


def _one_blas_thread() -> None:
    """Limits BLAS to one thread for the rest of the process (once). The layer's per-frame solves
    are a few hundred unknowns: threads do not speed them, and on a busy machine a threaded
    solve waits for its threads — measured 62 ms against 0.46 ms for one 193×193 solve under
    load. Results are the same: only the layer field, which is opt-in, asks for it."""
    global _BLAS_LIMIT
    if _BLAS_LIMIT is None:
        from threadpoolctl import threadpool_limits

        _BLAS_LIMIT = threadpool_limits(limits=1, user_api="blas")


class LayerReadout:
    """The ``layer`` marker field of one rigid pad (module docstring), for a gel's parameters:
    its influence functions, grid and the markers' nodes. ``markers(...)`` turns one instant's
    simulated contact into the markers' p_SM."""

    def __init__(self, gel):
        geometry = LayerGeometry(float(gel.width), float(gel.length), float(gel.thickness),
                                 float(gel.marker_spacing) / int(gel.layer_grid), float(gel.poissons_ratio))
        self.geometry = geometry
        self.grid = geometry.grid()
        ny, nz = geometry.nodes()
        rest = gel.marker_positions()[:, 1:]
        d = np.linalg.norm(rest[:, None, :] - self.grid[None, :, :], axis=2)
        self.marker_nodes = np.argmin(d, axis=1)
        if not np.allclose(d[np.arange(len(rest)), self.marker_nodes], 0.0, atol=1e-9):
            raise ValueError("gripper.gel.marker_field layer needs the markers on the pad's marker-pitch "
                             "grid: (width − (marker_cols − 1)·marker_spacing)/2 and the same along the "
                             "length must be whole multiples of marker_spacing")
        iy, iz = np.arange(len(self.grid)) % ny, np.arange(len(self.grid)) // ny
        h = geometry.pitch
        self.node_area = (h * h * np.where((iy == 0) | (iy == ny - 1), 0.5, 1.0)
                          * np.where((iz == 0) | (iz == nz - 1), 0.5, 1.0))  # m², the hat's integral
        self.C = influence_matrix(geometry, float(gel.hydroelastic_modulus))
        rows = (3 * self.marker_nodes[:, None] + np.arange(3)).ravel()
        self._C_markers = np.ascontiguousarray(self.C[rows])  # the markers' rows, m/N
        _one_blas_thread()
        self.k_s = float(gel.shear_stiffness)
        self.k_theta = float(gel.k_theta())
        self.rest = gel.marker_positions()

    def solve(self, depth: np.ndarray, pressure: np.ndarray, u_yz: np.ndarray, theta: float,
              mu) -> ContactSolution:
        """The layer under the pad's contact: ``depth`` (m) and ``pressure`` (Pa) at the grid
        nodes, the pad body's shear ``u_yz`` (m) and twist ``theta`` (rad) on its joints, the
        contact's friction coefficient ``mu`` (per node, or one)."""
        f_n = np.maximum(pressure, 0.0) * self.node_area  # N: the simulated pressure at the nodes
        return solve_contact(self.C, self.grid, depth, mu, float(f_n[depth > 0].sum()),
                             self.k_s * np.asarray(u_yz, dtype=float), self.k_theta * float(theta))

    def markers(self, solution: ContactSolution) -> np.ndarray:
        """(n, 3) p_SM of the markers under ``solution``, m."""
        return self.rest + (self._C_markers @ solution.force.ravel()).reshape(-1, 3)
