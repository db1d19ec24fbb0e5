"""Partial slip on the ``distributed`` gel pad: a ramped tangential load under a curved indenter.

Rig (the FEM cross-check's conventions, :mod:`tacman_drake.studies.fem`): the project's gripper
welded to the world, left finger locked at 30 mm, gravity off; a rigid-hydroelastic sphere of
radius ``radius`` on a prismatic x → prismatic y → revolute x chain in the left pad's sensor frame
S. The x axis is force-controlled to the normal load P (ramped over ``normal_ramp``); then, for
``load="shear"``, the y axis carries a tangential force Q ramped linearly from 0 to ``q_max``·μP
over ``ramp_time`` (the twist axis held), for ``load="twist"`` the twist axis a torque ramped to
``q_max`` × the Winkler contact's friction-torque limit μ·P·8a/15 (y held). Force axes are PD
axes with p = 0 and viscous damping, implicit in SAP. Friction is Drake's (μ 0.8 both sides).

Per sample the study records Q, the sphere's y, every cell's y deflection and the solver's contact
force on every cell (ground truth from the plant). A contact cell is *slipping* when its friction
force reaches the cone, |F_t| ≥ 0.98·μ·F_n, otherwise *stuck* (SAP's regularised stiction lets a
stuck contact creep, so a displacement test would call every cell slipping). The stuck area
fraction is compared with Cattaneo–Mindlin's (c/a)² = (1 − Q/μP)^(2/3) (Hertz) and with the
brush model's own prediction (:func:`brush_stick_fraction`).

The run, :func:`run_partial_slip`, is set up by a :class:`PartialSlipParams`.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from tacman_drake.gripper import GripperParams, cell_name, make_gripper_sdf
from tacman_drake.validation import check_nonnegative, check_positive, check_positive_fields, check_real


def brush_stick_fraction(q_ratio, contact_depths: np.ndarray, k_n: float, k_f: float,
                         mu: float) -> np.ndarray:
    """Stuck fraction of the contact cells of a Winkler brush under a rigid indenter carrying
    Q = q_ratio·μP (pure math): all stuck cells move with the indenter by u; a cell slips where
    k_f·u > μ·k_n·d_c (d_c its depth); u solves Σ_stuck k_f·u + Σ_slip μ·k_n·d_c = Q."""
    d = np.sort(np.asarray(contact_depths, float))  # ascending: the shallow cells slip first
    P = k_n * d.sum()
    out = []
    for q in np.atleast_1d(q_ratio):
        Q = q * mu * P
        frac = 0.0
        for j in range(len(d) + 1):  # j cells (the j shallowest) slipping
            n_stuck = len(d) - j
            if n_stuck == 0:
                break
            u = (Q - mu * k_n * d[:j].sum()) / (n_stuck * k_f)
            if k_f * u <= mu * k_n * d[j] + 1e-15 and (j == 0 or k_f * u >= mu * k_n * d[j - 1] - 1e-15):
                frac = n_stuck / len(d)
                break
        out.append(frac)
    return np.array(out)


@dataclass
class PartialSlipResult:
    load: str
    """"shear" (a force Q along S y) or "twist" (a torque Q about S x)."""
    limit: float
    """The load's gross-slip limit it was ramped against: μP (N) or the Winkler contact's
    friction torque μ·P·8a/15 (N·m)."""
    t: np.ndarray
    """(T,) s."""
    Q: np.ndarray
    """(T,) commanded tangential force (N) or torque (N·m)."""
    P: float
    """Normal load, N."""
    mu: float
    sphere_y: np.ndarray
    """(T,) m."""
    cell_y: np.ndarray
    """(T, cells²) cell deflection along S y, m."""
    friction_ratio: np.ndarray
    """(T, cells²) |F_t|/(μ·F_n) of each cell's contact force (the solver's, about the contact
    normal), 0 off contact."""
    touching: np.ndarray
    """(T, cells²) bool: the cell is in contact at that sample."""
    contact: np.ndarray
    """(cells²,) cells in contact when the tangential ramp starts."""
    depth: np.ndarray
    """(cells²,) their penetration depth then, m."""
    t_ramp: float
    slip_ratio: float
    """A cell slips once |F_t| ≥ slip_ratio·μ·F_n."""
    wall_time: float

    def stuck(self) -> np.ndarray:
        """(T, cells²) bool: contact cells whose friction force is below ``slip_ratio``·μ·F_n —
        inside the friction cone, i.e. sticking (Coulomb: a sliding contact sits on the cone)."""
        return (self.friction_ratio < self.slip_ratio) & self.touching

    def stuck_fraction(self) -> np.ndarray:
        """(T,) stuck cells over the cells in contact at that sample."""
        return self.stuck().sum(axis=1) / np.maximum(self.touching.sum(axis=1), 1)

    def cells_limit(self, gel) -> float:
        """The gross-slip limit of the cells in contact at the ramp's start: μ·Σ N_c (N) for
        shear, μ·Σ N_c·r_c (N·m) for twist, N_c = E·A_cell·d_c/H their normal forces."""
        from tacman_drake.gel_field import cell_centres

        N = gel.cell_normal_stiffness() * self.depth * self.contact
        if self.load == "shear":
            return float(self.mu * N.sum())
        r = np.linalg.norm(cell_centres(gel.width, gel.length, gel.cells), axis=1)
        return float(self.mu * (N * r).sum())

    def gross_slip_index(self) -> int:
        """First sample at which no contact cell is stuck (−1: never)."""
        idx = np.nonzero((self.stuck_fraction() == 0) & (self.t > self.t_ramp))[0]
        return int(idx[0]) if len(idx) else -1


LOADS = ("shear", "twist")


@dataclass
class PartialSlipParams:
    """One partial-slip run's set-up (:func:`run_partial_slip`; the rig is the module docstring's):
    every field has a default, the shear run of docs/studies.md "Partial slip (distributed pad)"
    (an 8 N press of a 20 mm sphere, ramped over 0.6 s to 1.15 × μP) on ``GripperParams()``.
    :meth:`validate` raises ValueError naming the field (``PartialSlipParams.radius must be …``);
    :func:`run_partial_slip` calls it.
    """

    gripper: GripperParams = field(default_factory=GripperParams)
    """The gripper; the run uses a copy whose ``gel.shear_model`` is ``"distributed"`` (whatever
    this one's is)."""
    load: str = "shear"
    """``"shear"`` (a force Q along S y, the twist axis held) or ``"twist"`` (a torque Q about
    S x, y held)."""
    normal_force: float = 8.0
    """Normal load P pressing the sphere into the left pad, N."""
    radius: float = 0.02
    """Radius of the rigid sphere, m."""
    q_max: float = 1.15
    """Top of the tangential ramp, dimensionless: × μP for shear, × the Winkler contact's
    friction-torque limit μ·P·8a/15 for twist."""
    normal_ramp: float = 0.15
    """The normal load ramps up from 0 over this time, s."""
    settle: float = 0.1
    """Hold at P after the normal ramp, before the tangential ramp starts, s."""
    ramp_time: float = 0.6
    """Duration of the tangential ramp from 0 to its top, s (the run ends with it)."""
    time_step: float = 0.003
    """Plant (SAP) step, which is also the sample period, s."""
    slip_ratio: float = 0.98
    """A contact cell slips once |F_t| ≥ this × μ·F_n, dimensionless, in (0, 1]."""
    sphere_mu: float = 0.8
    """Coulomb coefficient of the sphere (static = dynamic), dimensionless; Drake combines it with
    ``gripper.gel.mu`` (2μ₁μ₂/(μ₁+μ₂))."""

    def resolved_gripper(self) -> GripperParams:
        """A copy of ``gripper`` with the ``distributed`` pad: the gripper the run uses."""
        gp = copy.deepcopy(self.gripper)
        gp.gel.shear_model = "distributed"
        return gp

    def validate(self) -> None:
        """Raises ValueError naming the offending ``PartialSlipParams.`` field (or the gripper's,
        ``gripper.…``)."""
        self.resolved_gripper().validate()
        P = "PartialSlipParams."
        if self.load not in LOADS:
            raise ValueError(f"{P}load must be 'shear' or 'twist', got {self.load!r}")
        check_positive_fields(self, P, ("normal_force", "radius", "q_max", "normal_ramp", "ramp_time",
                                        "time_step", "sphere_mu"))
        check_nonnegative(P + "settle", self.settle)
        if not 0 < check_real(P + "slip_ratio", self.slip_ratio) <= 1:
            raise ValueError(f"{P}slip_ratio must be in (0, 1], got {self.slip_ratio}")


def run_partial_slip(params: PartialSlipParams) -> PartialSlipResult:
    """Presses a sphere into the left pad with ``params.normal_force`` (N) and ramps a tangential
    force along S y (``load="shear"``) or a torque about S x (``load="twist"``) to ``params.q_max``
    × its gross-slip limit over ``params.ramp_time`` (s); see the module docstring for the rig and
    :class:`PartialSlipParams` for the set-up.

    Raises ValueError for a bad ``params`` (:meth:`PartialSlipParams.validate`, before anything is
    built) and RuntimeError (from Drake) if the SAP solver fails to converge.
    """
    if not isinstance(params, PartialSlipParams):
        raise TypeError(f"run_partial_slip takes a PartialSlipParams, e.g. PartialSlipParams(load='twist'), "
                        f"got {type(params).__name__}")
    params.validate()

    from pydrake.geometry import Sphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.multibody.tree import (FixedOffsetFrame, PdControllerGains, PrismaticJoint, RevoluteJoint,
                                        SpatialInertia)
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from tacman_drake.proximity import rigid_hydroelastic_properties
    from tacman_drake.studies.slip import combine_mu

    wall0 = time.perf_counter()
    gp = params.resolved_gripper()
    gel = gp.gel
    # The fields the rig below reads.
    load, normal_force, radius, q_max = params.load, params.normal_force, params.radius, params.q_max
    normal_ramp, settle, ramp_time = params.normal_ramp, params.settle, params.ramp_time
    time_step, slip_ratio, sphere_mu = params.time_step, params.slip_ratio, params.sphere_mu
    mu = combine_mu(gel.mu, sphere_mu)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=time_step, discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback"), builder)
    grip = Parser(plant, "gripper").AddModelsFromString(make_gripper_sdf(gp), "sdf")[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("gripper_base", grip))
    q_f = 0.03  # the pads 60 mm apart: the sphere clears the right pad
    X_WS = RigidTransform([q_f, 0.0, gp.finger_length])
    inst = plant.AddModelInstance("indenter")
    base = plant.AddFrame(FixedOffsetFrame("indenter_base", plant.world_frame(), X_WS))
    link = plant.AddRigidBody("indenter_x", inst, SpatialInertia.SolidBoxWithMass(0.001, 0.01, 0.01, 0.01))
    sphere = plant.AddRigidBody("sphere", inst, SpatialInertia.SolidSphereWithMass(0.05, radius))
    # Sphere centre at x = −radius − gap in S (S x points into the gel).
    gap = 1e-4
    plant.RegisterCollisionGeometry(sphere, RigidTransform([-radius, 0, 0]), Sphere(radius), "sphere",
                                    rigid_hydroelastic_properties(sphere_mu, resolution_hint=0.001))
    link_y = plant.AddRigidBody("indenter_y", inst, SpatialInertia.SolidBoxWithMass(0.001, 0.01, 0.01, 0.01))
    jx = plant.AddJoint(PrismaticJoint("indenter_x", base, link.body_frame(), [1.0, 0, 0]))
    jy = plant.AddJoint(PrismaticJoint("indenter_y", link.body_frame(), link_y.body_frame(), [0, 1.0, 0]))
    jt = plant.AddJoint(RevoluteJoint("indenter_theta", link_y.body_frame(), sphere.body_frame(),
                                      [1.0, 0, 0]))
    gains = {"shear": ((0.0, 30.0), (0.0, 5.0), (50.0, 0.05)),
             "twist": ((0.0, 30.0), (1.0e6, 300.0), (0.0, 0.002))}[load]
    for j, (kp, kd) in zip((jx, jy, jt), gains):
        plant.AddJointActuator(j.name(), j, 1e3).set_controller_gains(PdControllerGains(p=kp, d=kd))
    jx.set_default_translation(-gap)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    t_ramp = normal_ramp + settle
    T = t_ramp + ramp_time
    P = float(normal_force)
    # Winkler paraboloid (p = E·(d0 − r²/2R)/H): P = π·E·R·d0²/H, contact radius a = √(2R·d0),
    # friction-torque limit μ·P·8a/15. The ramp's top is q_max × the limit.
    d0 = math.sqrt(P * gel.thickness / (math.pi * gel.hydroelastic_modulus * radius))
    a = math.sqrt(2 * radius * d0)
    limit = mu * P if load == "shear" else mu * P * 8 * a / 15
    Qm = q_max * limit
    breaks = np.array([0.0, normal_ramp, t_ramp, T])
    zero4 = [0.0, 0.0, 0.0, 0.0]
    ramp = [0.0, 0.0, 0.0, Qm]
    uff = np.array([[0.0, P, P, P], ramp if load == "shear" else zero4, zero4 if load == "shear" else ramp])
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(breaks, uff)))
    builder.Connect(src.get_output_port(), plant.get_actuation_input_port(inst))
    zero = builder.AddSystem(TrajectorySource(PiecewisePolynomial(np.zeros((6, 1)))))
    builder.Connect(zero.get_output_port(), plant.get_desired_state_input_port(inst))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    n_act = plant.num_actuated_dofs(grip)
    plant.get_actuation_input_port(grip).FixValue(pc, np.zeros(n_act))
    port = plant.get_desired_state_input_port(grip)
    port.FixValue(pc, np.zeros(port.size()))
    for side in ("left", "right"):
        plant.GetJointByName(f"{side}_finger_joint", grip).set_translation(pc, q_f)
    plant.GetJointByName("left_finger_joint", grip).Lock(pc)
    n = gel.cells**2
    cells_y = [plant.GetJointByName(f"{cell_name('left', c)}_shear_y_joint", grip) for c in range(n)]
    cell_index = {int(plant.GetBodyByName(cell_name("left", c), grip).index()): c for c in range(n)}
    log_t, log_y, log_c, log_r, log_k = [], [], [], [], []
    contact = np.zeros(n, bool)
    depth = np.zeros(n)
    sim.Initialize()
    k = 0
    while (k + 1) * time_step <= T + 1e-12:
        k += 1
        t = k * time_step
        sim.AdvanceTo(t)
        if not contact.any() and t >= t_ramp - 1e-9:
            cr = plant.get_contact_results_output_port().Eval(pc)
            for i in range(cr.num_point_pair_contacts()):
                info = cr.point_pair_contact_info(i)
                c = cell_index.get(int(info.bodyA_index()), cell_index.get(int(info.bodyB_index())))
                if c is not None:
                    contact[c] = True
                    depth[c] = info.point_pair().depth
        cr = plant.get_contact_results_output_port().Eval(pc)
        ratio = np.zeros(n)
        touching = np.zeros(n, bool)
        for i in range(cr.num_point_pair_contacts()):
            info = cr.point_pair_contact_info(i)
            c = cell_index.get(int(info.bodyA_index()), cell_index.get(int(info.bodyB_index())))
            if c is not None:
                F = np.asarray(info.contact_force())  # in W
                nhat = np.asarray(info.point_pair().nhat_BA_W)  # the contact normal (tilts with the sphere)
                f_n = float(F @ nhat)
                f_t = np.linalg.norm(F - f_n * nhat)
                ratio[c] = f_t / (mu * abs(f_n)) if abs(f_n) > 0 else 0.0
                touching[c] = abs(f_n) > 0
        log_t.append(t)
        log_y.append(jy.get_translation(pc))
        log_c.append([j.get_translation(pc) for j in cells_y])
        log_r.append(ratio)
        log_k.append(touching)
    t = np.array(log_t)
    Q = np.interp(t, breaks, uff[1] if load == "shear" else uff[2])
    return PartialSlipResult(load=load, limit=limit, t=t, Q=Q, P=P, mu=mu, sphere_y=np.array(log_y),
                             cell_y=np.array(log_c),
                             friction_ratio=np.array(log_r), touching=np.array(log_k),
                             contact=contact, depth=depth, t_ramp=t_ramp,
                             slip_ratio=slip_ratio, wall_time=time.perf_counter() - wall0)


def summarize(r: PartialSlipResult, gel, qs=(0.2, 0.4, 0.6, 0.8, 0.9, 0.95)) -> dict:
    """Stuck fraction measured / brush model / Cattaneo–Mindlin at Q/Q_lim = qs (Q_lim =
    ``cells_limit``), and the measured gross-slip load over Q_lim."""
    from tacman_drake.gel_field import cattaneo_mindlin_stick_ratio

    frac = r.stuck_fraction()
    q_ratio = r.Q / r.cells_limit(gel)
    k_f = gel.cell_stiffness()[0]
    brush = (brush_stick_fraction(qs, r.depth[r.contact], gel.cell_normal_stiffness(), k_f, r.mu)
             if r.load == "shear" else np.full(len(qs), np.nan))
    g = r.gross_slip_index()
    return {"load": r.load, "limit": r.cells_limit(gel), "q": list(qs),
            "measured": [float(np.interp(q, q_ratio[r.t > r.t_ramp], frac[r.t > r.t_ramp])) for q in qs],
            "brush": brush.tolist(),
            "cattaneo_mindlin": (cattaneo_mindlin_stick_ratio(np.array(qs) * r.mu * r.P, r.P, r.mu)
                                 ** 2).tolist(),
            "contact_cells": int(r.contact.sum()),
            "gross_slip_q": float(q_ratio[g]) if g >= 0 else math.nan,
            "wall_time": r.wall_time}


def layer_stuck_fractions(gel, normal_force: float = 8.0, radius: float = 0.02,
                          q_ratios=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)) -> dict:
    """Partial slip of the layer marker field (``gel.marker_field: layer``,
    :mod:`tacman_drake.gel_layer`) under a sphere, as its readout solves it: the contact of a rigid
    sphere of ``radius`` (m) pressed with ``normal_force`` P (N) into the rigid pad's Winkler gel
    (penetration d0 − r²/2R with P = π·E·R·d0²/H, the plant's hydroelastic pad), handed to the
    layer's contact solve with a tangential force Q = q·μP along S y for each ``q_ratios`` entry
    (each in [0, 1)). The layer sticks its contact as one rigid motion and lets a node slip once
    its shear passes μ times its normal force.

    Each row's ``stuck_fraction`` is the stuck nodes over the contact's nodes (those the sphere
    presses, depth > 0: the contact area Cattaneo–Mindlin's a bounds, each node a square of the
    grid's pitch), set beside (c/a)² = (1 − q)^(2/3); ``contact_nodes`` is how many the solve kept
    in contact at that load (the layer lets a node lift off). Pure: no plant, no simulation (the
    readout's own solve, on the same influence functions). ValueError for a q outside [0, 1), a
    contact of fewer than 7 nodes or one that reaches the pad's edge."""
    from tacman_drake.gel_field import cattaneo_mindlin_stick_ratio
    from tacman_drake.gel_layer import LayerReadout, solve_contact

    check_positive("layer_stuck_fractions: normal_force", normal_force)
    check_positive("layer_stuck_fractions: radius", radius)
    q_ratios = [check_real("layer_stuck_fractions: q", q) for q in q_ratios]
    if not q_ratios or any(not 0 <= q < 1 for q in q_ratios):
        raise ValueError(f"layer_stuck_fractions: each q must be in [0, 1) (Q below μP), got {q_ratios}")
    readout = LayerReadout(gel)
    grid = readout.grid
    d0 = math.sqrt(normal_force * gel.thickness / (math.pi * gel.hydroelastic_modulus * radius))
    a = math.sqrt(2 * radius * d0)
    if a >= 0.5 * min(gel.width, gel.length):
        raise ValueError(f"layer_stuck_fractions: the contact ({1e3 * a:.1f} mm radius) reaches the pad's "
                         f"edge ({1e3 * gel.width / 2:g} mm): a smaller normal force or sphere")
    depth = d0 - np.sum(grid**2, axis=1) / (2 * radius)
    pressed = int((depth > 0).sum())
    if pressed < 7:
        raise ValueError(f"layer_stuck_fractions: the contact covers {pressed} grid nodes (at least 7): "
                         "a larger normal force or sphere")
    mu = gel.mu
    rows = []
    for q in q_ratios:
        Q = q * mu * normal_force
        sol = solve_contact(readout.C, grid, depth, mu, normal_force, np.array([Q, 0.0]), 0.0)
        stuck = float((sol.contact & ~sol.slipping).sum()) / pressed
        cm = float(cattaneo_mindlin_stick_ratio(Q, normal_force, mu) ** 2)
        rows.append({"q": float(q), "stuck_fraction": round(stuck, 4), "cattaneo_mindlin": round(cm, 4),
                     "difference": round(stuck - cm, 4), "contact_nodes": int(sol.contact.sum())})
    return {"normal_force": float(normal_force), "radius": float(radius), "mu": mu,
            "contact_radius_mm": round(1e3 * a, 3), "pressed_nodes": pressed,
            "node_spacing_mm": round(1e3 * float(np.min(np.diff(np.unique(grid[:, 0])))), 3),
            "rows": rows}
