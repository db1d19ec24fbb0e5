"""FEM cross-check of the hydroelastic gel pad: the same loads on a Drake ``DeformableModel`` pad.

The station's pad (:mod:`tacman_drake.gripper`, :mod:`tacman_drake.sensor`) is a rigid body with a
compliant-hydroelastic box (normal deformation ΔN = p·H/E under each marker) hung from the finger
by compliant shear/twist joints (tangential deformation = a rigid translation + twist of the whole
pad). This module builds a continuum model of the same gel block and loads both models
identically, so the two marker fields can be compared marker by marker.

FEM pad
    A structured tetrahedral mesh of the 24 × 24 × 4 mm block (:func:`make_gel_mesh`; each hex
    cell is split into 6 Kuhn tetrahedra along a main diagonal, reflected on odd cell indices so
    no diagonal direction is preferred; the mesh conforms across cells). It is written as
    legacy-VTK text and registered, in memory, as a deformable body
    (``DeformableModel.RegisterDeformableBody``: Drake meshes only a ``Mesh`` (.vtk) or a
    ``Sphere`` for deformables, not a ``Box``). Material: linear-corotated, Young's modulus E =
    ``gel.hydroelastic_modulus`` unless overridden, Poisson's ratio 0.45 (see
    :class:`FemParams`). The back face (S x = H) is held by ``AddFixedConstraint`` to a rigid
    backing body. The backing sits on a *locked* prismatic joint: a fixed constraint to a body
    welded to the world fails in pydrake 1.51.1 with "Adding constraint to a clique with zero
    number of velocities is not allowed."
    Markers are points of the reference front face (S x = 0) at the 7 × 7 marker positions,
    carried by barycentric interpolation in the tetrahedron that contains them (so any mesh
    resolution works; with 3 mm or 1.5 mm cells they coincide with vertices).

Hydroelastic pad
    The project's own gripper (``make_gripper_sdf``) welded to the world, left finger locked at
    a fixed opening, read by the project's :class:`~tacman_drake.sensor.GelSightSensor` (the
    noise-free ``read``), exactly as in ``tests/test_gel_physics.py``.

Loads (identical in both rigs; a rigid "loader" body on a prismatic x → y → z → revolute x chain
in the pad's sensor frame S, every axis a PD-controlled actuator, implicit in SAP; a PD axis with
p = 0 is a pure force/torque axis with viscous damping):

- ``press``: the flat indenter of the hydroelastic press test (10 mm thick, covering S z > 1.5 mm,
  i.e. marker rows 4..6, and past the pad in y) is driven in position from a small gap to the
  depth ``press_depth`` (stiff PD), all other axes held.
- ``shear``: a square rigid plate (``plate_size``) is pressed with the normal force
  ``normal_force`` and then pulled along S +y with ``shear_force`` (z and twist held). The force
  reaches the gel only through Coulomb friction (μ = gel.mu on both sides), as on the robot.
- ``twist``: the same plate, the same normal force, then the torque ``torque`` about S +x
  (y and z held).

Sign conventions are the sensor's: p_SM in the pad's sensor frame S, x along the inward normal,
so ΔN = p_SM.x > 0 is a marker pushed into the gel (the FEM front face may also bulge out:
ΔN < 0, which the hydroelastic sensor cannot show), ΔS = p_SM.yz − rest.

Nothing here is used by the station: it is an offline cross-check (``diagrams/fem_crosscheck.py``).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    GeometryInstance,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    VolumeElement,
    VolumeMesh,
)
from pydrake.math import RigidTransform
from pydrake.multibody.fem import DeformableBodyConfig, MaterialModel
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from tacman_drake.contact import kabsch
from tacman_drake.gripper import GelParams, GripperParams, make_gripper_sdf
from tacman_drake.sensor import GelSightSensor
from tacman_drake.proximity import rigid_hydroelastic_properties
from tacman_drake.validation import (
    check_int,
    check_nonnegative,
    check_positive,
    check_positive_fields,
    check_real,
)

LOADS = ("press", "shear", "twist")
HYDRO_TIME_STEP = 0.003  # s, the station's plant step (tacman_drake.scenario)
HYDRO_FINGER_OPENING = 0.02  # m, left finger locked here (as in tests/test_gel_physics.py)


# ----------------------------------------------------------------------------------------------
# Mesh
# ----------------------------------------------------------------------------------------------

@dataclass
class GelMesh:
    """A tetrahedral mesh of the gel block in the pad's sensor frame S (metres).

    The block is 0 ≤ x ≤ H (x = inward normal: front face x = 0 touches the world, back face
    x = H is bonded to the backing), |y| ≤ w/2, |z| ≤ l/2.
    """

    vertices: np.ndarray
    """(n, 3) reference vertex positions p_SV."""
    tets: np.ndarray
    """(m, 4) vertex indices, ordered so that every tetrahedron has positive volume
    ((b − a)·((c − a) × (d − a)) > 0, Drake's VolumeMesh convention)."""
    resolution: tuple
    """Cells (n_y, n_z, n_x) along S y (width), S z (length), S x (thickness)."""
    front: np.ndarray
    """Indices of the vertices on the front face x = 0."""
    back: np.ndarray
    """Indices of the vertices on the back face x = H."""

    @property
    def thickness(self) -> float:
        return float(self.vertices[:, 0].max())

    def volumes(self) -> np.ndarray:
        """Signed volume of every tetrahedron, m³."""
        a, b, c, d = (self.vertices[self.tets[:, k]] for k in range(4))
        return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0

    def vtk_text(self) -> str:
        """The mesh as a legacy-VTK ASCII unstructured grid (cell type 10 = tetrahedron)."""
        lines = ["# vtk DataFile Version 3.0", "tacman_drake gel pad", "ASCII",
                 "DATASET UNSTRUCTURED_GRID", f"POINTS {len(self.vertices)} double"]
        lines += [f"{x!r} {y!r} {z!r}" for x, y, z in self.vertices.tolist()]
        lines.append(f"CELLS {len(self.tets)} {5 * len(self.tets)}")
        lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in self.tets.tolist()]
        lines.append(f"CELL_TYPES {len(self.tets)}")
        lines += ["10"] * len(self.tets)
        return "\n".join(lines) + "\n"

    def write_vtk(self, path) -> None:
        with open(path, "w") as f:
            f.write(self.vtk_text())

    def drake_shape(self) -> Mesh:
        """A ``Mesh`` shape backed by the in-memory .vtk text (no file needed)."""
        return Mesh(InMemoryMesh(mesh_file=MemoryFile(self.vtk_text(), ".vtk", "gel_pad.vtk")))

    def to_volume_mesh(self) -> VolumeMesh:
        return VolumeMesh([VolumeElement(*map(int, t)) for t in self.tets],
                          [np.asarray(v, dtype=float) for v in self.vertices])

    def barycentric(self, points: np.ndarray, tol: float = 1e-9):
        """(tet index (k,), weights (k, 4)) of the tetrahedron containing each reference point.

        Raises ValueError for a point outside the mesh (beyond ``tol`` in barycentric terms).
        """
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        V, T = self.vertices, self.tets
        a = V[T[:, 0]]
        M = np.stack([V[T[:, 1]] - a, V[T[:, 2]] - a, V[T[:, 3]] - a], axis=2)  # (m, 3, 3)
        Minv = np.linalg.inv(M)
        rel = p[:, None, :] - a[None, :, :]  # (k, m, 3)
        l123 = np.einsum("mij,kmj->kmi", Minv, rel)  # (k, m, 3)
        lam = np.concatenate([1.0 - l123.sum(axis=2, keepdims=True), l123], axis=2)  # (k, m, 4)
        worst = lam.min(axis=2)  # (k, m)
        best = np.argmax(worst, axis=1)
        rows = np.arange(len(p))
        if np.any(worst[rows, best] < -tol):
            bad = p[worst[rows, best] < -tol]
            raise ValueError(f"points outside the gel mesh: {bad.tolist()}")
        w = np.clip(lam[rows, best], 0.0, None)
        return best, w / w.sum(axis=1, keepdims=True)


def make_gel_mesh(gel: Optional[GelParams] = None, resolution=(12, 12, 3),
                  split: str = "mirrored") -> GelMesh:
    """A structured tetrahedral mesh of the gel block (``gel.width`` × ``gel.length`` ×
    ``gel.thickness``), ``resolution`` = cells (n_y, n_z, n_x): 6·n_y·n_z·n_x tetrahedra,
    (n_y + 1)(n_z + 1)(n_x + 1) vertices. ``split``: "mirrored" (default) or "kuhn", see below."""
    gel = gel or GelParams()
    ny, nz, nx = (int(r) for r in resolution)
    if min(ny, nz, nx) < 1:
        raise ValueError(f"resolution needs at least one cell per axis, got {resolution}")
    xs = np.linspace(0.0, gel.thickness, nx + 1)
    ys = np.linspace(-gel.width / 2, gel.width / 2, ny + 1)
    zs = np.linspace(-gel.length / 2, gel.length / 2, nz + 1)
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    vertices = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)

    def index(i, j, k):
        return (i * (ny + 1) + j) * (nz + 1) + k

    ci, cj, ck = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    cell = [ci.ravel(), cj.ravel(), ck.ravel()]
    # Kuhn (Freudenthal) split: one tetrahedron per monotone path from a corner of the cell to
    # the opposite corner (6 paths = 6 tetrahedra); every face is cut along the diagonal through
    # those two corners. "mirrored": each cell's split is reflected along every axis on which its
    # index is odd (the 3-D "union jack"), so the diagonals alternate and the mesh has no
    # preferred diagonal direction; shared faces still get the same diagonal (a face normal to
    # axis a is cut according to the parities along the other two axes, which the two cells
    # sharing it have in common), so the mesh conforms. "kuhn": the plain, unreflected split.
    if split not in ("mirrored", "kuhn"):
        raise ValueError(f"split must be 'mirrored' or 'kuhn', got {split!r}")
    flip = [(c % 2 == 1) if split == "mirrored" else np.zeros_like(c, dtype=bool) for c in cell]
    tets = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        local = [np.zeros_like(cell[0]) for _ in range(3)]
        path = []
        for step in (None,) + perm:
            if step is not None:
                local[step] = local[step] + 1
            path.append(index(*[c + np.where(f, 1 - d, d) for c, f, d in zip(cell, flip, local)]))
        tets.append(np.stack(path, axis=1))
    tets = np.concatenate(tets, axis=0)
    mesh = GelMesh(vertices, tets, (ny, nz, nx), np.array([], int), np.array([], int))
    flip = mesh.volumes() < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    mesh.tets = tets
    mesh.front = np.nonzero(np.isclose(vertices[:, 0], 0.0))[0]
    mesh.back = np.nonzero(np.isclose(vertices[:, 0], gel.thickness))[0]
    return mesh


# ----------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------

@dataclass
class FemParams:
    """The FEM pad."""

    resolution: tuple = (12, 12, 3)
    """Cells (n_y, n_z, n_x); 12 × 12 × 3 gives 2 × 2 × 1.33 mm cells, 2592 tetrahedra."""
    youngs_modulus: Optional[float] = None
    """Young's modulus, Pa. None: ``gel.hydroelastic_modulus`` (the two are different quantities,
    see README "FEM cross-check")."""
    poissons_ratio: float = 0.45
    """Silicone gels are nearly incompressible (ν ≈ 0.47–0.5). Linear tetrahedra lock
    volumetrically as ν → 0.5 (far too stiff in bending/indentation), so 0.45 is the usual
    compromise (Drake's own deformable examples use 0.45): clearly rubber-like bulging, without
    locking dominating at 1–2 mm element size."""
    mass_density: float = 1100.0
    """kg/m³, silicone (pad mass 2.5 g; the hydroelastic pad body is 4 g with its window)."""
    stiffness_damping: float = 0.005
    """Rayleigh stiffness damping β, s: overdamps the pad's ≈ 3 kHz modes so the quasi-static
    loads settle within the hold (creep time constant ≈ β)."""
    material: str = "linear_corotated"
    """One of linear_corotated (Drake's default), corotated, neohookean, linear."""
    time_step: float = 0.002
    """s. Deformable–rigid contact runs in SAP's near-rigid regime with a compliance set by the
    step: at 5 ms the 12×12×3 pad at E = 2e5 Pa gave the same shear field as at 3 ms but 42 µm of
    indenter penetration, while a softer (E = 6.8e4 Pa) or finer (16×16×4) pad chattered or
    lost stiction; 2 ms settles all three loads (README "FEM cross-check")."""
    contact_resolution_hint: float = 0.001
    """m; tessellation of the rigid plate for deformable contact."""

    def modulus(self, gel: GelParams) -> float:
        return float(self.youngs_modulus if self.youngs_modulus is not None
                     else gel.hydroelastic_modulus)

    def validate(self, prefix: str = "FemParams.") -> None:
        """Raises ValueError naming the offending field, ``prefix`` first (e.g.
        ``FemSlipParams.fem.resolution[1]``)."""
        F = prefix
        try:
            res = tuple(self.resolution)
        except TypeError:
            res = (self.resolution,)
        if len(res) != 3:
            raise ValueError(f"{F}resolution must be three cell counts (n_y, n_z, n_x), got {res}")
        for k, r in enumerate(res):
            check_int(f"{F}resolution[{k}]", r, 1)
        if self.youngs_modulus is not None:
            check_positive(F + "youngs_modulus", self.youngs_modulus)
        if not 0 <= check_real(F + "poissons_ratio", self.poissons_ratio) < 0.5:
            raise ValueError(f"{F}poissons_ratio must be in [0, 0.5), got {self.poissons_ratio}")
        check_positive_fields(self, F, ("mass_density", "time_step", "contact_resolution_hint"))
        check_nonnegative(F + "stiffness_damping", self.stiffness_damping)
        try:
            material_model(self.material)
        except ValueError as e:
            raise ValueError(str(e).replace("FemParams.", F)) from None


def parse_resolution(text: str) -> tuple:
    """``"NYxNZxNX"`` (or ``"NY,NZ,NX"``) → (n_y, n_z, n_x), each an int ≥ 1: the scripts'
    ``--resolution`` type. ValueError saying what is wrong (argparse reports it as the
    argument's error when raised as ``argparse.ArgumentTypeError``; see :func:`resolution_arg`)."""
    parts = text.replace(",", "x").lower().split("x")
    try:
        res = tuple(int(p) for p in parts)
    except ValueError:
        raise ValueError(f"resolution must be integers NYxNZxNX, got {text!r}") from None
    if len(res) != 3 or min(res) < 1:
        raise ValueError(f"resolution is NYxNZxNX cells >= 1, e.g. 12x12x3; got {text!r}")
    return res


def resolution_arg(text: str) -> tuple:
    """:func:`parse_resolution` as an argparse ``type`` (its ValueError → ArgumentTypeError)."""
    try:
        return parse_resolution(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


_MATERIALS = {"linear_corotated": MaterialModel.kLinearCorotated,
              "corotated": MaterialModel.kCorotated,
              "neohookean": MaterialModel.kNeoHookean,
              "linear": MaterialModel.kLinear}


@dataclass
class LoadParams:
    """The three loads (identical for both pads)."""

    press_depth: float = 1.0e-3
    """m; indenter face this far into the gel (the project's operating ΔN ≈ 1 mm)."""
    press_edge: float = 1.5e-3
    """m; the indenter covers S z > press_edge (marker rows 4..6), as the hydroelastic press test."""
    plate_size: float = 0.015
    """m; square plate for shear/twist, centred: covers the inner 5 × 5 markers (|y|, |z| ≤ 6 mm),
    the outer ring (9 mm) is 1.5 mm outside its edge. ≈ the project's 15 mm bar."""
    normal_force: float = 8.0
    """N; plate squeeze for shear and twist (hydroelastic depth 8·H/(E·A) = 0.71 mm)."""
    shear_force: float = 2.0
    """N along S +y (the force of the hydroelastic shear test; 31 % of μ·F_n)."""
    torque: float = 0.005
    """N·m about S +x (the torque of the hydroelastic twist test; ≈ 14 % of the plate's
    friction-torque limit μ·F_n·0.383·a)."""
    gap: float = 0.1e-3
    """m; initial gap plate ↔ gel."""
    plate_thickness: float = 0.010
    """m."""
    plate_mass: float = 0.02
    """kg."""
    normal_ramp: float = 0.3
    """Fraction of the simulation time over which the normal load (press depth or force) ramps up."""
    tangential_ramp: float = 0.35
    """Fraction over which the tangential force / torque ramps, after the normal ramp."""

    def validate(self) -> None:
        for name in ("press_depth", "plate_size", "normal_force", "plate_thickness", "plate_mass"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LoadParams.{name} must be > 0")
        if not (0 < self.normal_ramp and 0 <= self.tangential_ramp
                and self.normal_ramp + self.tangential_ramp < 1):
            raise ValueError("LoadParams ramps must leave a hold phase")


# Loader axes: prismatic x, y, z then revolute x, in S. Stiff holds and viscous damping.
_K_HOLD_LIN = 1.0e6   # N/m
_K_HOLD_ROT = 50.0    # N·m/rad
_D_FORCE_LIN = 50.0   # N·s/m on a force-controlled linear axis
_D_FORCE_ROT = 0.002  # N·m·s/rad on a torque-controlled axis


def _loader_plan(load: str, lp: LoadParams, T: float):
    """(gains [(p, d)] × 4, breaks, q_d(t) (4,), u_ff(t) (4,)) for one load."""
    m = lp.plate_mass + 0.003
    d_hold_lin = 2.0 * math.sqrt(_K_HOLD_LIN * m)
    inertia = lp.plate_mass * 2 * lp.plate_size**2 / 12.0
    d_hold_rot = max(2.0 * math.sqrt(_K_HOLD_ROT * inertia), 1e-3)
    t1 = lp.normal_ramp * T
    t2 = (lp.normal_ramp + lp.tangential_ramp) * T
    hold_lin, hold_rot = (_K_HOLD_LIN, d_hold_lin), (_K_HOLD_ROT, d_hold_rot)
    force_lin, force_rot = (0.0, _D_FORCE_LIN), (0.0, _D_FORCE_ROT)
    if load == "press":
        gains = [hold_lin, hold_lin, hold_lin, hold_rot]

        def q_d(t):
            s = min(t / t1, 1.0)
            return np.array([-lp.gap + s * (lp.gap + lp.press_depth), 0.0, 0.0, 0.0])

        def u_ff(t):
            return np.zeros(4)
        breaks = [0.0, t1, T]
    elif load in ("shear", "twist"):
        gains = ([force_lin, force_lin, hold_lin, hold_rot] if load == "shear"
                 else [force_lin, hold_lin, hold_lin, force_rot])

        def q_d(t):
            return np.zeros(4)

        def u_ff(t):
            fn = lp.normal_force * min(t / t1, 1.0)
            s = float(np.clip((t - t1) / (t2 - t1), 0.0, 1.0))
            if load == "shear":
                return np.array([fn, s * lp.shear_force, 0.0, 0.0])
            return np.array([fn, 0.0, 0.0, s * lp.torque])
        breaks = [0.0, t1, t2, T]
    else:
        raise ValueError(f"unknown load {load!r}; choose from {LOADS}")
    return gains, breaks, q_d, u_ff


def _loader_shape(load: str, gel: GelParams, lp: LoadParams):
    """(Box, pose of the box in the plate frame): the plate frame's origin is the centre of the
    plate's contact face (x = 0 on the face, the box lies at x < 0)."""
    t = lp.plate_thickness
    if load == "press":
        far = max(gel.width, gel.length)  # well past the pad on its open sides
        lo_z, hi_z = lp.press_edge, far
        return Box(t, 2 * far, hi_z - lo_z), RigidTransform([-t / 2, 0.0, (lo_z + hi_z) / 2])
    return Box(t, lp.plate_size, lp.plate_size), RigidTransform([-t / 2, 0.0, 0.0])


class _Loader:
    """The rigid loading plate on its x → y → z → θx chain, based at X_WS."""

    def __init__(self, plant, builder, X_WS: RigidTransform, load: str, gel: GelParams,
                 lp: LoadParams, simulation_time: float, resolution_hint: float = 0.001):
        self.load = load
        self.instance = plant.AddModelInstance("loader")
        self.gains, self.breaks, self.q_d, self.u_ff = _loader_plan(load, lp, simulation_time)
        base = plant.AddFrame(FixedOffsetFrame("loader_base", plant.world_frame(), X_WS))
        tiny = SpatialInertia.SolidBoxWithMass(0.001, 0.01, 0.01, 0.01)
        links = [plant.AddRigidBody(f"loader_{n}", self.instance, tiny) for n in ("x", "y", "z")]
        shape, X_PG = _loader_shape(load, gel, lp)
        size = shape.size()
        self.plate = plant.AddRigidBody("plate", self.instance, SpatialInertia.SolidBoxWithMass(
            lp.plate_mass, *size))
        plant.RegisterCollisionGeometry(
            self.plate, X_PG, shape, "plate",
            rigid_hydroelastic_properties(gel.mu, resolution_hint=resolution_hint))
        plant.RegisterVisualGeometry(self.plate, X_PG, shape, "plate", [0.3, 0.3, 0.8, 0.5])
        parents = [base] + [b.body_frame() for b in links]
        children = [b.body_frame() for b in links] + [self.plate.body_frame()]
        self.joints = []
        for k, (name, P, C) in enumerate(zip(("x", "y", "z", "theta"), parents, children)):
            if k < 3:
                axis = np.eye(3)[k]
                joint = plant.AddJoint(PrismaticJoint(f"loader_{name}", P, C, axis))
            else:
                joint = plant.AddJoint(RevoluteJoint(f"loader_{name}", P, C, [1.0, 0.0, 0.0]))
            actuator = plant.AddJointActuator(f"loader_{name}", joint, 1e4)
            p, d = self.gains[k]
            actuator.set_controller_gains(PdControllerGains(p=p, d=d))
            self.joints.append(joint)
        self.joints[0].set_default_translation(-lp.gap)
        self._builder = builder
        self._plant = plant

    def connect(self):
        plant, builder = self._plant, self._builder
        breaks = np.array(self.breaks)
        xd = np.column_stack([np.concatenate([self.q_d(t), np.zeros(4)]) for t in breaks])
        uff = np.column_stack([self.u_ff(t) for t in breaks])
        src_x = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(breaks, xd)))
        src_u = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(breaks, uff)))
        builder.Connect(src_x.get_output_port(), plant.get_desired_state_input_port(self.instance))
        builder.Connect(src_u.get_output_port(), plant.get_actuation_input_port(self.instance))

    def state(self, plant_context):
        """(q (4,), v (4,)): plate x (depth, m), y, z (m), θ (rad) in S, and rates."""
        q = np.array([self.joints[k].get_translation(plant_context) for k in range(3)]
                     + [self.joints[3].get_angle(plant_context)])
        v = np.array([self.joints[k].get_translation_rate(plant_context) for k in range(3)]
                     + [self.joints[3].get_angular_rate(plant_context)])
        return q, v

    def axis_forces(self, t: float, plant_context) -> np.ndarray:
        """Generalized force each loader axis applies (PD + feed-forward), N or N·m. At rest this
        is what the gel pushes back with (x: the normal force)."""
        q, v = self.state(plant_context)
        kp = np.array([g[0] for g in self.gains])
        kd = np.array([g[1] for g in self.gains])
        return kp * (self.q_d(t) - q) - kd * v + self.u_ff(t)


# ----------------------------------------------------------------------------------------------
# The two rigs
# ----------------------------------------------------------------------------------------------

def _plant_config(time_step: float) -> MultibodyPlantConfig:
    return MultibodyPlantConfig(time_step=time_step, discrete_contact_approximation="sap",
                                contact_model="hydroelastic_with_fallback")


def plant_config(time_step: float) -> MultibodyPlantConfig:
    """The plant configuration of both rigs (SAP, hydroelastic with fallback) at ``time_step``, s:
    for other rigs that load the same FEM pad (:mod:`tacman_drake.studies.fem_slip`)."""
    return _plant_config(time_step)


def material_model(name: str) -> MaterialModel:
    """Drake's ``MaterialModel`` for a ``FemParams.material`` name; ValueError for another name."""
    if name not in _MATERIALS:
        raise ValueError(f"FemParams.material must be one of {', '.join(_MATERIALS)}, got {name!r}")
    return _MATERIALS[name]


class FemRig:
    """The FEM pad (S = world) bonded to a backing, loaded by the loader."""

    def __init__(self, gel: GelParams, fem: FemParams, load: str, lp: LoadParams,
                 simulation_time: float):
        self.gel, self.fem, self.lp = gel, fem, lp
        self.mesh = make_gel_mesh(gel, fem.resolution)
        self.rest = gel.marker_positions()
        self.marker_tets, self.marker_weights = self.mesh.barycentric(self.rest)
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlant(_plant_config(fem.time_step), builder)
        props = ProximityProperties()
        AddContactMaterial(dissipation=gel.hunt_crossley_dissipation,
                           friction=CoulombFriction(gel.mu, gel.mu), properties=props)
        instance = GeometryInstance(RigidTransform(), self.mesh.drake_shape(), "gel_fem")
        instance.set_proximity_properties(props)
        config = DeformableBodyConfig()
        config.set_youngs_modulus(fem.modulus(gel))
        config.set_poissons_ratio(fem.poissons_ratio)
        config.set_mass_density(fem.mass_density)
        config.set_stiffness_damping_coefficient(fem.stiffness_damping)
        config.set_material_model(_MATERIALS[fem.material])
        model = plant.mutable_deformable_model()
        self.body_id = model.RegisterDeformableBody(instance, config, 1.0)
        # Rigid backing behind the back face, on a prismatic joint that is locked at run time.
        H, tb = gel.thickness, 0.006
        self.backing = plant.AddRigidBody("backing", SpatialInertia.SolidBoxWithMass(
            0.06, tb, gel.width, gel.length))
        frame = plant.AddFrame(FixedOffsetFrame("backing_rail", plant.world_frame(),
                                                RigidTransform([H + tb / 2, 0.0, 0.0])))
        self.backing_joint = plant.AddJoint(PrismaticJoint(
            "backing_x", frame, self.backing.body_frame(), [1.0, 0.0, 0.0]))
        # Vertices of the reference mesh (pose X_BD in the backing B) inside a 0.2 mm slab
        # around the back face are fixed to B.
        X_BD = RigidTransform([-(H + tb / 2), 0.0, 0.0])
        slab = Box(0.2e-3, gel.width + 2e-3, gel.length + 2e-3)
        model.AddFixedConstraint(self.body_id, self.backing, X_BD, slab,
                                 RigidTransform([-tb / 2, 0.0, 0.0]))
        self.loader = _Loader(plant, builder, RigidTransform(), load, gel, lp, simulation_time,
                              fem.contact_resolution_hint)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
        plant.Finalize()
        self.loader.connect()
        self.plant = plant
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.backing_joint.Lock(self.plant_context)

    def vertex_positions(self) -> np.ndarray:
        """(n, 3) current vertex positions in S (= world here)."""
        return self.plant.deformable_model().GetPositions(self.plant_context, self.body_id).T

    def markers(self) -> np.ndarray:
        """p_SM (49, 3): the front-face material points at the marker positions."""
        q = self.vertex_positions()
        return np.einsum("kj,kjd->kd", self.marker_weights,
                         q[self.mesh.tets[self.marker_tets]])


class HydroRig:
    """The project's gripper + GelSightSensor (left pad), loaded by the same loader."""

    def __init__(self, params: GripperParams, load: str, lp: LoadParams, simulation_time: float,
                 time_step: float = HYDRO_TIME_STEP, q: float = HYDRO_FINGER_OPENING):
        self.params, self.gel = params, params.gel
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlant(_plant_config(time_step), builder)
        self.gripper = Parser(plant, "gripper").AddModelsFromString(make_gripper_sdf(params), "sdf")[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("gripper_base", self.gripper))
        X_WS = RigidTransform([q, 0.0, params.finger_length])  # left S at opening q, B = world
        self.loader = _Loader(plant, builder, X_WS, load, self.gel, lp, simulation_time)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
        plant.Finalize()
        self.loader.connect()
        self.sensor = builder.AddSystem(GelSightSensor(plant, "left", self.gel,
                                                       gripper_instance=self.gripper))
        builder.Connect(plant.get_contact_results_output_port(),
                        self.sensor.get_contact_results_input_port())
        builder.Connect(plant.get_body_poses_output_port(), self.sensor.get_body_poses_input_port())
        self.plant = plant
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        n_act = len(plant.GetJointActuatorIndices(self.gripper))
        plant.get_actuation_input_port(self.gripper).FixValue(self.plant_context, np.zeros(n_act))
        port = plant.get_desired_state_input_port(self.gripper)
        port.FixValue(self.plant_context, np.zeros(port.size()))
        for side in ("left", "right"):
            plant.GetJointByName(f"{side}_finger_joint", self.gripper).set_translation(
                self.plant_context, q)
        plant.GetJointByName("left_finger_joint", self.gripper).Lock(self.plant_context)
        self.rest = self.gel.marker_positions()

    def markers(self) -> np.ndarray:
        """p_SM (49, 3), the sensor's noise-free reading of the current physics."""
        p_SM, _, _ = self.sensor.read(self.plant.get_contact_results_output_port().Eval(self.plant_context),
                                      self.plant.get_body_poses_output_port().Eval(self.plant_context))
        return p_SM


# ----------------------------------------------------------------------------------------------
# Running and summarising
# ----------------------------------------------------------------------------------------------

def run_rig(rig, simulation_time: float, samples: int = 20) -> dict:
    """Simulates one rig to ``simulation_time``; returns the final markers, a marker time series
    (``samples`` evenly spaced times), the loader state and axis forces, and the wall time."""
    times = np.linspace(0.0, simulation_time, samples + 1)[1:]
    series = []
    rig.simulator.Initialize()
    t0 = time.perf_counter()
    for t in times:
        rig.simulator.AdvanceTo(float(t))
        series.append(rig.markers())
    wall = time.perf_counter() - t0
    q, v = rig.loader.state(rig.plant_context)
    out = {
        "markers": series[-1],
        "rest": rig.rest.copy(),
        "times": times,
        "series": np.array(series),
        "loader_q": q,
        "loader_v": v,
        "loader_force": rig.loader.axis_forces(simulation_time, rig.plant_context),
        "wall_time": wall,
        "real_time_factor": simulation_time / wall if wall > 0 else float("inf"),
    }
    if isinstance(rig, FemRig):
        out["vertices"] = rig.vertex_positions()
    return out


def outer_ring(gel: GelParams) -> np.ndarray:
    """Mask of the grid's outer ring (first/last row or column)."""
    r, c = np.divmod(np.arange(gel.marker_rows * gel.marker_cols), gel.marker_cols)
    return (r == 0) | (c == 0) | (r == gel.marker_rows - 1) | (c == gel.marker_cols - 1)


def centre_index(gel: GelParams) -> int:
    return (gel.marker_rows // 2) * gel.marker_cols + gel.marker_cols // 2


def covered_mask(load: str, gel: GelParams, lp: LoadParams) -> np.ndarray:
    """Markers geometrically under the loader's face (the contact set by construction)."""
    rest = gel.marker_positions()
    if load == "press":
        return rest[:, 2] > lp.press_edge
    half = lp.plate_size / 2
    return (np.abs(rest[:, 1]) < half) & (np.abs(rest[:, 2]) < half)


def _kabsch_summary(u: np.ndarray, v: np.ndarray, prefix: str) -> dict:
    from scipy.spatial.transform import Rotation

    if len(u) < 3:
        return {}
    T, rms = kabsch(u, v)
    rotvec = Rotation.from_matrix(T.R).as_rotvec()
    return {f"{prefix}_t": T.t.tolist(), f"{prefix}_t_norm": float(np.linalg.norm(T.t)),
            f"{prefix}_rot_deg": float(np.degrees(np.linalg.norm(rotvec))),
            f"{prefix}_rotvec_deg": np.degrees(rotvec).tolist(), f"{prefix}_rms": rms}


def summarize(run: dict, load: str, gel: GelParams, lp: LoadParams) -> dict:
    """Scalar metrics of one loaded marker set (SI units: m, N, rad; rotations also in deg).

    ΔN = p_SM.x, ΔS = |p_SM.yz − rest| per marker; centre = the middle marker, edge = mean over
    the outer ring; Kabsch (rest → loaded, 3-D, ``contact.kabsch``) over all 49 markers and over
    the markers under the loader; the loader's final pose and axis forces; the effective
    stiffness the load implies (normal F_n/depth, shear F_t/ΔS under the plate, twist τ/θ of the
    covered markers' Kabsch rotation about S x)."""
    markers, rest = run["markers"], run["rest"]
    cover = covered_mask(load, gel, lp)
    dN = markers[:, 0] - rest[:, 0]
    dS_vec = markers[:, 1:] - rest[:, 1:]
    dS = np.linalg.norm(dS_vec, axis=1)
    ring = outer_ring(gel)
    q, force = run["loader_q"], run["loader_force"]
    out = {
        "dN_max": float(dN.max()), "dN_min": float(dN.min()), "dN_mean": float(dN.mean()),
        "dN_covered": float(dN[cover].mean()), "dN_uncovered": float(dN[~cover].mean()),
        "dS_max": float(dS.max()), "dS_mean": float(dS.mean()),
        "dS_centre": float(dS[centre_index(gel)]), "dS_edge": float(dS[ring].mean()),
        "dS_covered_vec": dS_vec[cover].mean(axis=0).tolist(),
        "plate_q": np.asarray(q).tolist(), "plate_force": np.asarray(force).tolist(),
        "normal_force": float(force[0]), "plate_depth": float(q[0]),
        "penetration": float(q[0] - dN[cover].mean()),
    }
    series = run.get("series")
    if series is not None and len(series) >= 5:
        # Settling check: largest marker motion over the last fifth of the run (creep, chatter).
        k = int(round(0.8 * len(series))) - 1
        out["drift"] = float(np.linalg.norm(series[-1] - series[k], axis=1).max())
    out.update(_kabsch_summary(rest, markers, "kabsch"))
    out.update(_kabsch_summary(rest[cover], markers[cover], "kabsch_covered"))
    out["k_normal"] = float(force[0] / dN[cover].mean()) if dN[cover].mean() > 0 else float("nan")
    if load == "shear":
        s = dS_vec[cover, 0].mean()
        out["k_shear"] = float(force[1] / s) if s > 0 else float("nan")
        out["slip"] = float(q[1] - s)  # plate travel minus gel travel under it, m
    if load == "twist":
        theta = out["kabsch_covered_rotvec_deg"][0] * math.pi / 180.0
        out["k_twist"] = float(force[3] / theta) if theta > 0 else float("nan")
        out["slip"] = float(q[3] - theta)  # rad
    return out


def compare(fem: np.ndarray, hydro: np.ndarray) -> dict:
    """Per-marker agreement of two loaded marker sets: RMS differences (m), correlation of ΔN."""
    out = {"rms_dN_diff": float(np.sqrt(np.mean((fem[:, 0] - hydro[:, 0]) ** 2))),
           "rms_dS_diff": float(np.sqrt(np.mean(np.sum((fem[:, 1:] - hydro[:, 1:]) ** 2, axis=1))))}
    a, b = fem[:, 0], hydro[:, 0]
    out["corr_dN"] = float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else float("nan")
    return out


def analytic(gel: GelParams, fem: FemParams, lp: LoadParams) -> dict:
    """Reference stiffnesses of both models (SI), for the README discussion.

    Hydroelastic: k_s, k_θ are the joint gains; the normal stiffness of a flat contact of area A
    is E_h·A/H (minus the side-face falloff of the box field). FEM: shear modulus
    G = E/(2(1 + ν)); a uniform traction on the whole face shears the layer with G·A_pad/H (and
    twists it with G·J/H, J = A(w² + l²)/12); a laterally confined layer compresses with the
    P-wave (oedometric) modulus M = E(1 − ν)/((1 + ν)(1 − 2ν)), an unconfined one with E."""
    E, nu, H = fem.modulus(gel), fem.poissons_ratio, gel.thickness
    A = gel.width * gel.length
    G = E / (2 * (1 + nu))
    return {"E_hydro": gel.hydroelastic_modulus, "E_fem": E, "nu": nu, "G_fem": G,
            "M_fem": E * (1 - nu) / ((1 + nu) * (1 - 2 * nu)),
            "k_s_hydro": gel.shear_stiffness, "k_theta_hydro": gel.k_theta(),
            "k_s_fem_full_face": G * A / H,
            "k_theta_fem_full_face": G * A * (gel.width**2 + gel.length**2) / 12 / H,
            "k_n_hydro_plate": gel.hydroelastic_modulus * lp.plate_size**2 / H}


def load_fem_runs(path, gel: GelParams) -> dict:
    """{load: (FEM run dict, GelMesh)} from an .npz written by ``diagrams/fem_crosscheck.py``, so
    a later run can compare another hydroelastic pad with the same FEM results without the
    3.6 min of FEM (``run_crosscheck(fem_runs=...)``)."""
    import json

    d = np.load(path)
    params = json.loads(str(d["summary_json"]))["params"]
    mesh = make_gel_mesh(gel, tuple(params["fem"]["resolution"]))
    out = {}
    for load in [str(x) for x in d["loads"]]:
        if f"{load}_fem_markers" not in d:
            continue
        run = {key: d[f"{load}_fem_{key}"] for key in ("markers", "series", "times", "loader_q",
                                                        "loader_force", "vertices")}
        run.update(rest=d["rest"], wall_time=float("nan"), real_time_factor=float("nan"),
                   build_time=0.0, reused_from=str(path))
        out[load] = (run, mesh)
    return out


def run_crosscheck(loads=LOADS, *, gripper: Optional[GripperParams] = None,
                   fem: Optional[FemParams] = None, lp: Optional[LoadParams] = None,
                   simulation_time: float = 0.5, samples: int = 20, log=None,
                   fem_runs: Optional[dict] = None) -> dict:
    """Runs every load on both pads. Returns {"loads": {load: {"fem": run, "hydro": run,
    "mesh", "fem_summary", "hydro_summary", "compare"}}, "params", "analytic"}. ``log(str)``
    gets one progress line per simulation. ``fem_runs`` ({load: (run, mesh)}, from
    :func:`load_fem_runs`) supplies the FEM side instead of simulating it (same loads and
    parameters assumed)."""
    gripper = gripper or GripperParams()
    fem = fem or FemParams()
    lp = lp or LoadParams()
    lp.validate()
    fem.validate()
    gel = gripper.gel
    for load in loads:
        if load not in LOADS:
            raise ValueError(f"unknown load {load!r}; choose from {LOADS}")
    results = {"loads": {}, "analytic": analytic(gel, fem, lp),
               "params": {"fem": asdict(fem), "loads": asdict(lp), "gel": asdict(gel),
                          "simulation_time": simulation_time, "hydro_time_step": HYDRO_TIME_STEP}}
    for load in loads:
        entry = {"errors": {}}
        for model in ("hydro", "fem"):
            if model == "fem" and fem_runs is not None and load in fem_runs:
                entry["fem"], entry["mesh"] = fem_runs[load]
                continue
            t0 = time.perf_counter()
            try:
                rig = (FemRig(gel, fem, load, lp, simulation_time) if model == "fem"
                       else HydroRig(gripper, load, lp, simulation_time))
                build = time.perf_counter() - t0
                run = run_rig(rig, simulation_time, samples)
            except Exception as exc:  # a load Drake cannot do: record it, keep going
                entry["errors"][model] = f"{type(exc).__name__}: {exc}"
                if log:
                    log(f"{load:5s} {model:5s}: FAILED: {entry['errors'][model]}")
                continue
            run["build_time"] = build
            entry[model] = run
            if log:
                log(f"{load:5s} {model:5s}: {run['wall_time']:.1f} s wall for {simulation_time:g} s "
                    f"simulated (real-time factor {run['real_time_factor']:.3g}), build {build:.1f} s")
            if model == "fem":
                entry["mesh"] = rig.mesh
        entry["covered"] = covered_mask(load, gel, lp)
        for model in ("fem", "hydro"):
            if model in entry:
                entry[f"{model}_summary"] = summarize(entry[model], load, gel, lp)
        if "fem" in entry and "hydro" in entry:
            entry["compare"] = compare(entry["fem"]["markers"], entry["hydro"]["markers"])
        results["loads"][load] = entry
    return results
