"""GelSightSensor: a vision-based tactile sensor whose markers are moved by Drake's physics.

The pad is a rigid body hung from the finger by compliant joints (see :mod:`tacman_drake.gripper`);
its collision geometry is a compliant-hydroelastic box. Each marker M sits on the gel face. The
sensor reports, in the pad's sensor frame S (x along the inward normal):

- **normal deformation ΔN** (``p_SM.x``): how far the contact surface lies below the gel face along
  the marker's normal line. Drake's hydroelastic model says the compliant gel conforms to the rigid
  surface inside it, so this is the depth of the contact surface under the marker; the marker's
  pressure is read from the same surface's pressure field (for a box pad p = E·ΔN/H, H the gel
  thickness, wherever the face is the nearest boundary).
- **shear and twist** (``p_SM.y``, ``p_SM.z``): the pad body's pose in S, X_SP, applied to the
  marker's rest position p_PM. X_SP is the deflection of the pad's compliant shear joints, which
  SAP integrates implicitly; friction at the contact is what shears it, and slip is whatever the
  contact solver decides.

With ``gripper.gel.shear_model: distributed`` the pad is a grid of cells (:mod:`tacman_drake.gel_field`):
ΔN is the cells' point-contact penetration depth (interpolated bilinearly to the markers), and the
shear is the elastic layer's response to the forces the cells' deflections carry (their body
poses), u_M = W·K⁻¹·k_f·u_cells; pressure = E·ΔN/H.

Nothing is pinned to the handle and nothing is scripted: every number comes from the plant's
contact results and body poses.

Cost: one call (both inputs evaluated, per pad) is O(contact polygons × markers) in numpy; see
``tacman-drake bench`` for the measured time per call.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import LeafSystem

from tacman_drake.frames import STAMP_SIZE, frame_fate, frames_in_flight, update_ticks
from tacman_drake.gel_field import cell_centres, interpolation_matrix, layer_response_matrix
from tacman_drake.gel_layer import LayerReadout
from tacman_drake.gripper import GelParams, pad_body_names

_BARY_TOL = 1e-9  # slack on the barycentric point-in-triangle test (edges shared by two faces)
_EMPTY = -1.0  # an empty in-flight slot's arrival time (the state stays finite)
_MIN_FACING = 0.2  # |n·x̂| ≤ 0.2: a face tilted > 78.5° from the pad normal is a wall seen edge-on
_FACING2 = _MIN_FACING**2
# X.GetAsMatrix34() = [R | p], flattened row by row: where R (row-major) and then p are in it.
_R_THEN_P = np.array([0, 1, 2, 4, 5, 6, 8, 9, 10, 3, 7, 11])


def _transform_to_array(X: RigidTransform) -> np.ndarray:
    """X as 12 numbers: its rotation matrix row by row, then its translation (one copy of each)."""
    return X.GetAsMatrix34().ravel()[_R_THEN_P]


def _array_to_transform(a: np.ndarray) -> RigidTransform:
    return RigidTransform(RotationMatrix(np.asarray(a[:9]).reshape(3, 3)), np.asarray(a[9:12]))


def _twist_about_x(R: np.ndarray) -> float:
    """The rotation angle of R about x (rad): atan2(R_zy − R_yz, R_yy + R_zz)."""
    return float(np.arctan2(R[2, 1] - R[1, 2], R[1, 1] + R[2, 2]))


def fan_triangles(face_data) -> np.ndarray:
    """(nt, 3) vertex indices of the fan triangulation of a polygon mesh's ``face_data`` ([n, v_0,
    …, v_{n−1}] per face): (v_0, v_k, v_{k+1}) for k = 1 … n−2, face by face."""
    face_data = np.asarray(face_data)
    data = face_data.tolist()  # the scan for the faces' starts runs on Python ints: no numpy scalars
    starts = []
    i, size = 0, len(data)
    while i < size:  # one step per face (the face sizes vary)
        starts.append(i)
        i += int(data[i]) + 1
    starts = np.asarray(starts, dtype=int)
    per_face = face_data[starts] - 2 if len(starts) else np.zeros(0, dtype=int)
    if not np.sum(per_face):
        return np.zeros((0, 3), dtype=int)
    face = np.repeat(np.arange(len(starts)), per_face)
    k = np.arange(len(face)) - np.repeat(np.cumsum(per_face) - per_face, per_face) + 1  # 1 … n−2
    base = starts[face] + 1  # where each triangle's face's v_0 is
    return np.stack([face_data[base], face_data[base + k], face_data[base + k + 1]], axis=1)


@functools.lru_cache(maxsize=128)
def _fan_triangles_cached(face_data: tuple) -> np.ndarray:
    """:func:`fan_triangles` of a ``face_data`` tuple, remembered (read-only). A contact surface's
    polygons change far less often than its vertices move: most frames repeat a recent one's."""
    tris = fan_triangles(np.asarray(face_data, dtype=int))
    tris.flags.writeable = False
    return tris


def contact_surface_in_pad(surface, X_PW: RigidTransform):
    """Fan-triangulates a ContactSurface into the pad frame P.

    Returns (p_PV: (nv, 3) vertex positions in P, m; pressure: callable(vertex indices) → Pa;
    tris: (nt, 3) int indices, read-only for a polygon mesh). Pressure is evaluated lazily, only
    at the vertices that matter, each once.
    """
    if surface.is_triangle():
        mesh, field = surface.tri_mesh_W(), surface.tri_e_MN()
        tris = np.array([[t.vertex(0), t.vertex(1), t.vertex(2)] for t in mesh.triangles()], dtype=int)
    else:
        mesh, field = surface.poly_mesh_W(), surface.poly_e_MN()
        tris = _fan_triangles_cached(tuple(mesh.face_data()))
    nv = mesh.num_vertices()
    # One pybind call per vertex (pydrake 1.51's PolygonSurfaceMesh has no bulk accessor); their
    # bytes joined and read back as one (nv, 3) array, the same doubles bit for bit.
    p_WV = np.frombuffer(b"".join(map(mesh.vertex, range(nv))), dtype=float).reshape(nv, 3)
    p_PV = p_WV @ X_PW.rotation().matrix().T + X_PW.translation()

    def pressure(vertices: np.ndarray) -> np.ndarray:
        needed = np.zeros(nv, dtype=bool)
        needed[vertices] = True
        unique = np.flatnonzero(needed)  # ascending, each once
        values = np.empty(nv)  # only the needed entries are set, and only they are read
        values[unique] = np.fromiter(map(field.EvaluateAtVertex, unique.tolist()), float, len(unique))
        return values[vertices]

    return p_PV, pressure, tris


def depth_under_markers(p_PV: np.ndarray, pressure, tris: np.ndarray, yz_markers: np.ndarray,
                        bounds=None) -> tuple[np.ndarray, np.ndarray]:
    """Depth (x in P, m) and pressure (Pa) of the surface under each marker's normal line.

    Each triangle is projected onto the pad's y-z plane; a marker inside a projected triangle
    takes the barycentric interpolation of that triangle's vertex depths and pressures. Where
    several triangles cover a marker the deepest wins (the surface that displaced the gel there;
    of equally deep ones the first); a marker covered by none reads 0. ``pressure`` is either
    per-vertex values (nv,) or a callable mapping an int array of vertex indices to their
    pressures. ``bounds``: (lo, hi), the markers' (y, z) minima and maxima (m), if the caller has
    them at hand (a sensor's markers do not move).
    """
    if not callable(pressure):
        values = np.asarray(pressure, dtype=float)
        pressure = values.__getitem__
    m = len(yz_markers)
    depth = np.zeros(m)
    press = np.zeros(m)
    if len(tris) == 0:
        return depth, press
    lo, hi = (yz_markers.min(axis=0), yz_markers.max(axis=0)) if bounds is None else bounds
    # Coordinate-major corners, g[i, j] = coordinate i (x, y, z) of every triangle's corner j (a, b,
    # c): each row a contiguous (nt,) array, so every step below is a plain vector operation.
    g = p_PV.T.take(tris.T, axis=1)  # (3, 3, nt)
    ab, ac = g[:, 1] - g[:, 0], g[:, 2] - g[:, 0]  # (3, nt): b − a, c − a
    # Keep faces that face the pad (walls parallel to the normal, seen edge-on, would smear a
    # depth over a sliver) and whose bounding box meets the marker grid.
    n_x = ab[1] * ac[2] - ab[2] * ac[1]  # twice the area projected on the y-z plane
    n_y = ab[2] * ac[0] - ab[0] * ac[2]
    n_z = ab[0] * ac[1] - ab[1] * ac[0]
    nx2 = n_x * n_x
    facing = nx2 > _FACING2 * (nx2 + n_y * n_y + n_z * n_z)
    tri_hi = np.maximum(np.maximum(g[1:, 0], g[1:, 1]), g[1:, 2])  # (2, nt): the (y, z) bounding box
    tri_lo = np.minimum(np.minimum(g[1:, 0], g[1:, 1]), g[1:, 2])
    meets = (tri_hi >= lo[:, None]) & (tri_lo <= hi[:, None])
    kept = np.flatnonzero(facing & (np.abs(n_x) > 1e-14) & meets[0] & meets[1])
    nk = len(kept)
    if not nk:
        return depth, press
    g, ab, ac, det = g.take(kept, axis=2), ab.take(kept, axis=1), ac.take(kept, axis=1), n_x.take(kept)
    # Barycentric coordinates of every marker in every face (2-D, closed form), (m, nk) each.
    dy = yz_markers[:, 0:1] - g[1, 0]
    dz = yz_markers[:, 1:2] - g[2, 0]
    inv = 1.0 / det
    l1 = (dy * ac[2] - dz * ac[1]) * inv
    l2 = (dz * ab[1] - dy * ab[2]) * inv
    l0 = 1.0 - l1 - l2
    # The depth x under each marker in each face covering it (all three coordinates ≥ −tol; a NaN
    # is outside), −∞ elsewhere; interpolated only where inside (a few of the m·nk pairs).
    inside = np.flatnonzero(np.minimum(np.minimum(l0, l1), l2) >= -_BARY_TOL)  # flat (marker, face)
    if not len(inside):
        return depth, press
    face = inside % nk
    x = np.full(m * nk, -np.inf)
    x[inside] = (l0.take(inside) * g[0, 0].take(face) + l1.take(inside) * g[0, 1].take(face)
                 + l2.take(inside) * g[0, 2].take(face))
    x = x.reshape(m, nk)
    best = np.argmax(x, axis=1)  # the first of the deepest
    at = np.arange(0, m * nk, nk) + best  # each marker's (marker, face) in the flattened arrays
    x_best = x.take(at)
    hit = np.isfinite(x_best)
    if np.any(hit):
        at = at[hit]
        weights = np.stack([l0.take(at), l1.take(at), l2.take(at)], axis=1)  # (h, 3)
        depth[hit] = np.maximum(x_best[hit], 0.0)
        corners = tris.take(kept.take(best[hit]), axis=0)  # (h, 3) vertex indices
        press[hit] = np.maximum(np.sum(weights * pressure(corners), axis=1), 0.0)
    return depth, press


class GelSightSensor(LeafSystem):
    """A GelSight-type tactile pad with a labelled marker grid, read from the plant's physics.

    .. pydrake_system::

        name: GelSightSensor
        input_ports:
        - contact_results
        - body_poses
        output_ports:
        - markers
        - pressure
        - X_GS
        - frame_stamp

    - ``contact_results``: the plant's ContactResults (hydroelastic surfaces with pressure fields).
    - ``body_poses``: the plant's body poses (``std::vector<RigidTransform>``).
    - ``markers``: p_SM of the rows·cols markers, flattened marker-major (x, y, z per marker),
      metres, in the sensor frame S; marker k = row·cols + col (row along +z of S, col along +y).
      x is the normal deformation ΔN (≥ 0 pressed in); an undeformed marker reads (0, y0, z0).
    - ``pressure``: hydroelastic pressure under each marker, Pa.
    - ``X_GS``: pose of S in the gripper frame G (changes with the finger opening), from the
      finger's measured position — proprioception, as on the real gripper.

    All outputs are state (a new frame published when it arrives, the first at initialization),
    so the sensor adds no direct feedthrough. Gaussian noise N(0, noise_std²) is added to every marker
    coordinate, reproducibly from ``seed`` and the sample index. ``dropout`` (a fraction in
    [0, 1)) of the markers, drawn anew every frame from their own seeded stream, are reported
    missing, as a marker tracker loses markers: their three coordinates and pressure read NaN.

    Timing, as a camera and tracker deliver frames (:mod:`tacman_drake.frames`): frame k is
    exposed at k·``period`` (s) and arrives ``latency`` + N(0, ``latency_jitter``²) s later (the
    exposure-to-arrival delay, truncated at ±4σ and at 0); a frame whose jitter outlasts the next
    one's arrives after it (late: an older stamp than its predecessor). ``frame_drop`` (a
    probability in [0, 1)) loses a frame for good (its sequence number is skipped);
    ``frame_repeat`` makes the driver deliver the previous frame again in its place (old stamp,
    old sequence number: on the ports, no new frame). Markers, pressure, X_GS and the stamp are
    published together. The system updates ``update_ticks`` times per period so that arrivals
    between captures are resolved to ``arrival_resolution`` (s); once per period when every
    arrival falls on a capture instant. ``fault`` (an object with ``kind``,
    ``side``, ``start_time``, e.g. ``SensorFaultParams``) injects a failure on this side from
    ``start_time`` on: ``stale`` (nothing is delivered any more: the last frame stays on the
    ports with its stamp), ``lost`` (every marker NaN), ``nan`` / ``inf`` (every marker's y
    coordinate corrupt).

    - ``frame_stamp``: [t_capture (s), sequence number] of the published frame (its exposure time
      and the camera's frame counter, frame 0 at t = 0).

    With ``gel.marker_field`` ``layer`` the rigid pad's markers show the bonded layer's surface
    displacement under the contact (:mod:`tacman_drake.gel_layer`): ΔN may then be negative
    beside a contact (the layer bulges), and the shear falls off away from it. ``scene_graph``
    (optional) gives the contact pair's friction for the layer's local Coulomb limits (Drake's
    combination of both geometries' ``coulomb_friction``); without it the gel's own ``mu``.
    """

    def __init__(self, plant: MultibodyPlant, side: str, gel: GelParams, *, period: float = 0.01,
                 noise_std: float = 0.0, seed: int = 0, gripper_instance=None, dropout: float = 0.0,
                 latency: float = 0.0, frame_drop: float = 0.0, fault=None, latency_jitter: float = 0.0,
                 frame_repeat: float = 0.0, arrival_resolution: float = 0.005, scene_graph=None):
        super().__init__()
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        if not noise_std >= 0:  # also rejects NaN
            raise ValueError(f"noise_std must be >= 0, got {noise_std}")
        if int(seed) < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        if not 0 <= dropout < 1:  # also rejects NaN
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self._dropout = float(dropout)
        if not (np.isfinite(latency) and latency >= 0):
            raise ValueError(f"latency must be >= 0 s, got {latency}")
        if not 0 <= frame_drop < 1:
            raise ValueError(f"frame_drop must be in [0, 1), got {frame_drop}")
        if not 0 <= frame_repeat < 1:
            raise ValueError(f"frame_repeat must be in [0, 1), got {frame_repeat}")
        if not (np.isfinite(latency_jitter) and latency_jitter >= 0):
            raise ValueError(f"latency_jitter must be >= 0 s, got {latency_jitter}")
        if not arrival_resolution > 0:
            raise ValueError(f"arrival_resolution must be > 0 s, got {arrival_resolution}")
        self._timing = dict(period=float(period), latency=float(latency), jitter=float(latency_jitter),
                            drop=float(frame_drop), repeat=float(frame_repeat))
        self._slots = frames_in_flight(period, latency, latency_jitter)  # frames in flight, at most
        self._ticks = update_ticks(period, latency, latency_jitter, arrival_resolution)
        self._fault = (fault if fault is not None and getattr(fault, "kind", "") and fault.side == side
                       else None)
        kw = {} if gripper_instance is None else {"model_instance": gripper_instance}
        self._side = side
        self._stream = 0 if side == "left" else 1  # the side's index in every random stream
        self._period = float(period)
        self._noise_std = float(noise_std)
        self._seed = int(seed)
        self._distributed = gel.distributed
        self._layer = LayerReadout(gel) if gel.marker_field == "layer" else None
        self._gel_mu = float(gel.mu)
        self._inspector = None if scene_graph is None else scene_graph.model_inspector()
        self._pair_mu_cache = {}
        if self._distributed:
            cells = [plant.GetBodyByName(name, **kw) for name in pad_body_names(gel, side)]
            self._cell_indices = np.array([int(b.index()) for b in cells])
            self._cell_of_body = {int(b.index()): c for c, b in enumerate(cells)}
            self._cell_rest = cell_centres(gel.width, gel.length, gel.cells)
            rest_yz = gel.marker_positions()[:, 1:]
            self._W = interpolation_matrix(gel.width, gel.length, gel.cells, rest_yz)
            self._M = layer_response_matrix(gel.width, gel.length, gel.cells, gel.shear_modulus,
                                            gel.thickness, rest_yz, gel.membrane_thickness)
            self._cell_pressure_per_depth = gel.hydroelastic_modulus / gel.thickness  # Pa/m
            self._pad = cells[0]
            pad_bodies = cells
        else:
            self._pad = plant.GetBodyByName(f"{side}_pad", **kw)
            pad_bodies = [self._pad]
        finger = plant.GetBodyByName(f"{side}_finger", **kw)
        base = plant.GetBodyByName("gripper_base", **kw)
        self._pad_index = int(self._pad.index())
        self._finger_index = int(finger.index())
        self._base_index = int(base.index())
        self._X_FS = plant.GetFrameByName(f"{side}_sensor_frame", **kw).GetFixedPoseInBodyFrame()
        self._X_BG = plant.GetFrameByName("grasp_frame", **kw).GetFixedPoseInBodyFrame()
        self._pad_geometries = set()
        for body in pad_bodies:
            self._pad_geometries.update(plant.GetCollisionGeometriesForBody(body))
        if not self._pad_geometries:
            raise ValueError(f"{side}_pad has no collision geometry")
        self._p_PM = gel.marker_positions()
        self._n = len(self._p_PM)
        # The (y, z) points the rigid readout samples the contact at, and their bounds (m).
        self._yz = self._p_PM[:, 1:] if self._layer is None else self._layer.grid
        self._yz_bounds = (self._yz.min(axis=0), self._yz.max(axis=0))

        self._contact_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()] * plant.num_bodies()))
        n = self._n
        frame0 = np.concatenate([self._p_PM.ravel(), np.zeros(n), _transform_to_array(RigidTransform())])
        self._frame_size = F = len(frame0)
        # State: the published frame and its stamp [t_capture, seq]; the newest sequence number
        # captured; then one slot per frame in flight: [arrival (s; -1: empty), t_capture, seq,
        # repeated (1: the driver hands over the previous frame in its place), frame].
        self._slot_size = 4 + F
        x0 = np.concatenate([frame0, [0.0, 0.0, 0.0],
                             np.tile(np.concatenate([[_EMPTY, 0.0, 0.0, 0.0], frame0]), self._slots)])
        self._state = self.DeclareDiscreteState(x0)
        self._markers_port = self.DeclareVectorOutputPort(
            "markers", 3 * n, lambda ctx, out: out.SetFromVector(
                ctx.get_discrete_state(self._state).value()[: 3 * n]),
            prerequisites_of_calc={self.xd_ticket()})
        self._pressure_port = self.DeclareVectorOutputPort(
            "pressure", n, lambda ctx, out: out.SetFromVector(
                ctx.get_discrete_state(self._state).value()[3 * n : 4 * n]),
            prerequisites_of_calc={self.xd_ticket()})
        self._X_GS_port = self.DeclareAbstractOutputPort(
            "X_GS", lambda: AbstractValue.Make(RigidTransform()), self._calc_X_GS,
            prerequisites_of_calc={self.xd_ticket()})
        self._stamp_port = self.DeclareVectorOutputPort(
            "frame_stamp", STAMP_SIZE, lambda ctx, out: out.SetFromVector(
                ctx.get_discrete_state(self._state).value()[F : F + STAMP_SIZE]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(self._period / self._ticks, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

    # Convenience accessors in the Drake style.
    def get_contact_results_input_port(self):
        return self._contact_port

    def get_body_poses_input_port(self):
        return self._poses_port

    def get_markers_output_port(self):
        return self._markers_port

    def get_pressure_output_port(self):
        return self._pressure_port

    def get_X_GS_output_port(self):
        return self._X_GS_port

    def get_frame_stamp_output_port(self):
        return self._stamp_port

    @property
    def pad_geometries(self) -> frozenset:
        """The pad's collision geometries (GeometryId): the contact surfaces this sensor reads."""
        return frozenset(self._pad_geometries)

    @property
    def marker_rest_positions(self) -> np.ndarray:
        """p_SM of the undeformed markers, (n, 3), m."""
        return self._p_PM.copy()

    def _calc_X_GS(self, context, output):
        a = context.get_discrete_state(self._state).value()[4 * self._n :]
        output.set_value(_array_to_transform(a))

    def read(self, contact_results: ContactResults,
             body_poses) -> tuple[np.ndarray, np.ndarray, RigidTransform]:
        """The noise-free reading: (p_SM (n, 3), pressure (n,), X_GS) for the given physics."""
        if self._distributed:
            return self._read_distributed(contact_results, body_poses)
        X_WP = body_poses[self._pad_index]
        X_WS = body_poses[self._finger_index] @ self._X_FS
        X_WG = body_poses[self._base_index] @ self._X_BG
        X_SP = X_WS.inverse() @ X_WP
        X_PW = None  # X_WP.inverse(), once a contact touches the pad
        layer, pad = self._layer, self._pad_geometries
        yz, bounds = self._yz, self._yz_bounds
        depth = np.zeros(len(yz))
        press = np.zeros(len(yz))
        mu = None if layer is None else np.full(len(yz), self._gel_mu)
        for k in range(contact_results.num_hydroelastic_contacts()):
            surface = contact_results.hydroelastic_contact_info(k).contact_surface()
            if surface.id_M() not in pad and surface.id_N() not in pad:
                continue
            if X_PW is None:
                X_PW = X_WP.inverse()
            d, p = depth_under_markers(*contact_surface_in_pad(surface, X_PW), yz, bounds)
            deeper = d > depth
            depth[deeper] = d[deeper]
            press[deeper] = p[deeper]
            if layer is not None:
                other = surface.id_N() if surface.id_M() in pad else surface.id_M()
                mu[deeper] = self._pair_mu(other)
        if layer is not None:
            solution = layer.solve(
                depth, press, X_SP.translation()[1:], _twist_about_x(X_SP.rotation().matrix()), mu)
            return (layer.markers(solution), press[layer.marker_nodes], X_WG.inverse() @ X_WS)
        p_SM = self._p_PM @ X_SP.rotation().matrix().T + X_SP.translation()
        p_SM[:, 0] = depth
        return p_SM, press, X_WG.inverse() @ X_WS

    def _pair_mu(self, geometry_id) -> float:
        """The contact pair's Coulomb friction (Drake's combination 2·μ1·μ2/(μ1 + μ2) of the gel's
        and the other geometry's dynamic friction); the gel's own without a ``scene_graph``."""
        mu = self._pair_mu_cache.get(geometry_id)
        if mu is None:
            mu = self._gel_mu
            if self._inspector is not None:
                props = self._inspector.GetProximityProperties(geometry_id)
                if props is not None and props.HasProperty("material", "coulomb_friction"):
                    other = props.GetProperty("material", "coulomb_friction").dynamic_friction()
                    mu = 2 * mu * other / (mu + other) if mu + other > 0 else 0.0
            self._pair_mu_cache[geometry_id] = mu
        return mu

    def _read_distributed(self, contact_results, body_poses):
        """A segmented pad: the cells' displacements in S (their body poses) are the forces their
        contacts apply (k_f·u); the markers show the layer's response to them
        (``gel_field.layer_response_matrix``). ΔN is the cells' point-contact penetration depth,
        interpolated bilinearly; pressure = E·ΔN/H (the cells' Winkler columns)."""
        X_WS = body_poses[self._finger_index] @ self._X_FS
        X_WG = body_poses[self._base_index] @ self._X_BG
        X_SW = X_WS.inverse()
        R_SW, p_SW = X_SW.rotation().matrix(), X_SW.translation()
        p_WC = np.array([body_poses[i].translation() for i in self._cell_indices])
        u = (p_WC @ R_SW.T + p_SW)[:, 1:] - self._cell_rest  # (cells, 2) displacement in S
        depth = np.zeros(len(u))
        cell_of = self._cell_of_body
        for k in range(contact_results.num_point_pair_contacts()):
            info = contact_results.point_pair_contact_info(k)
            c = cell_of.get(int(info.bodyA_index()), cell_of.get(int(info.bodyB_index())))
            if c is not None:
                depth[c] = max(depth[c], info.point_pair().depth)
        p_SM = self._p_PM.copy()
        p_SM[:, 1:] += (self._M @ u.ravel()).reshape(-1, 2)
        p_SM[:, 0] = self._W @ depth
        return p_SM, p_SM[:, 0] * self._cell_pressure_per_depth, X_WG.inverse() @ X_WS

    def _frame(self, context, k: int) -> np.ndarray:
        """Frame ``k`` (exposed now) as the tracker reports it: noise, dropout and any fault applied."""
        p_SM, press, X_GS = self.read(self._contact_port.Eval(context), self._poses_port.Eval(context))
        if self._noise_std > 0:
            rng = np.random.default_rng([self._seed, self._stream, k])
            p_SM = p_SM + rng.normal(0.0, self._noise_std, p_SM.shape)
        if self._dropout > 0:  # read() returns fresh arrays: marked in place
            rng = np.random.default_rng([self._seed, self._stream, k, 1])  # its own stream: noise unchanged
            lost = rng.random(self._n) < self._dropout
            p_SM[lost] = np.nan
            press[lost] = np.nan
        f = self._fault
        if f is not None and f.kind != "stale" and context.get_time() >= f.start_time - 1e-9:
            if f.kind == "lost":
                p_SM[:] = np.nan
                press[:] = np.nan
            else:  # "nan" / "inf": a corrupt coordinate in every marker
                p_SM[:, 1] = np.nan if f.kind == "nan" else np.inf
        return np.concatenate([p_SM.ravel(), press, _transform_to_array(X_GS)])

    def fate(self, k: int):
        """When frame ``k`` arrives, and whether it is repeated (:func:`tacman_drake.frames.frame_fate`)."""
        return frame_fate(k, seed=self._seed, stream=self._stream, **self._timing)

    def _update(self, context, discrete_state):
        F, S = self._frame_size, self._slot_size
        t = context.get_time()
        x = np.array(context.get_discrete_state(self._state).value(), copy=True)
        slots = x[F + 3 :].reshape(self._slots, S)
        k = int(round(t / self._period))
        if abs(t - k * self._period) < 1e-9 and k > x[F + 2]:  # an exposure instant, not yet taken
            x[F + 2] = k
            fate = self.fate(k)
            if not fate.dropped:
                free = np.flatnonzero(slots[:, 0] == _EMPTY)
                if not free.size:  # cannot happen with frames_in_flight's bound; never drop silently
                    raise RuntimeError(f"GelSightSensor({self._side}): "
                                       f"more than {self._slots} frames in flight")
                slots[free[0], :4] = fate.arrival, fate.capture, k, float(fate.repeat)
                slots[free[0], 4:] = self._frame(context, k)
        f = self._fault
        frozen = f is not None and f.kind == "stale" and t >= f.start_time - 1e-9
        due = np.flatnonzero((slots[:, 0] != _EMPTY) & (slots[:, 0] <= t + 1e-9))
        if len(due) > 1:
            due = due[np.argsort(slots[due, 0], kind="stable")]  # in order of arrival
        for j in due:
            if not frozen and not slots[j, 3]:
                x[:F] = slots[j, 4:]
                x[F : F + 2] = slots[j, 1:3]
            slots[j, 0] = _EMPTY
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)  # slots is a view into x

    def _initialize(self, context, discrete_state):
        """The first frame, exposed at initialization (t0; frame 0 at t0 = 0) and published at once
        (the tracker has seen nothing older), numbered as the last exposure instant at or before
        t0; nothing in flight."""
        F = self._frame_size
        t0 = context.get_time()
        k0 = max(0, int(math.floor(t0 / self._period + 1e-9)))
        x = np.array(context.get_discrete_state(self._state).value(), copy=True)
        x[:F] = self._frame(context, k0)
        x[F : F + 3] = t0, k0, k0
        x[F + 3 :].reshape(self._slots, self._slot_size)[:, 0] = _EMPTY
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
