"""System tests of the gel fingertip: gripper SDF + Drake contact physics + GelSightSensor.

Every expected value is analytic (geometry, E·d/H, F/k_s, τ/k_θ, 2·μ·F_n), never the code's own
output. Each test builds its own small diagram: a SAP MultibodyPlant (2 ms), the gripper welded to
world at a tilted pose X_WB, rigid test bodies, and one GelSightSensor per pad. Gravity is off.

Run: make test   (or: .venv/bin/python -m pytest \
    tests/test_gel_physics.py -q)

Holding the fingers: the left finger joint is set to the opening q and ``Lock``-ed; the right finger
follows through the SDF's ``drake:mimic`` coupler. (Locking both joints of the coupler pair makes
SAP fail with a NaN Hessian on pydrake 1.51.1, so only the left one is locked.)
"""

import math

import numpy as np
import pytest
from pydrake.geometry import (
    Box,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import FixedOffsetFrame, PrismaticJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    Demultiplexer,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from tacman_drake.gripper import GelParams, GripperParams, make_gripper_sdf
from tacman_drake.scenario import Scenario
from tacman_drake.sensor import GelSightSensor
from tacman_drake.proximity import rigid_hydroelastic_properties

# The station's own time step: the physics is checked where it is used (3 ms passes every
# tolerance here; at 4 ms the shear before slip onset misses μF_n/k_s by more than 10 %).
DT = Scenario().plant_config.time_step
# A deliberately generic pose of the gripper base in world: nothing may assume world-aligned axes.
X_WB = RigidTransform(RollPitchYaw(0.3, -0.2, 0.5), [0.1, -0.2, 0.4])


# ----------------------------------------------------------------------------------------------
# Analytic geometry (from the documented conventions, not from the package's code paths)
# ----------------------------------------------------------------------------------------------

def _analytic_markers(gel: GelParams) -> np.ndarray:
    """Rest p_SM: marker k = row·cols + col, row along +z of S, col along +y, pitch s, centred."""
    out = []
    for row in range(gel.marker_rows):
        for col in range(gel.marker_cols):
            y = (col - (gel.marker_cols - 1) / 2) * gel.marker_spacing
            z = (row - (gel.marker_rows - 1) / 2) * gel.marker_spacing
            out.append([0.0, y, z])
    return np.array(out)


def _X_BS(side: str, q: float, L: float) -> RigidTransform:
    """Sensor frame S in the gripper base B for finger opening q (G at (0, 0, L) in B)."""
    if side == "left":
        return RigidTransform([q, 0.0, L])
    return RigidTransform(RotationMatrix.MakeZRotation(math.pi), [-q, 0.0, L])


def _k_theta(gel: GelParams) -> float:
    """Torsion of a uniform shear layer of stiffness k_s over a w × l pad."""
    return gel.shear_stiffness * (gel.width**2 + gel.length**2) / 12.0


# ----------------------------------------------------------------------------------------------
# A small rig: plant + scene graph + gripper welded at X_WB + sensors
# ----------------------------------------------------------------------------------------------

class Rig:
    def __init__(self, params: GripperParams | None = None, add_bodies=None, sensor_kw=None):
        self.params = params or GripperParams()
        self.gel = self.params.gel
        self.builder = DiagramBuilder()
        config = MultibodyPlantConfig(time_step=DT, discrete_contact_approximation="sap",
                                      contact_model="hydroelastic_with_fallback")
        self.plant, self.scene_graph = AddMultibodyPlant(config, self.builder)
        plant = self.plant
        self.gripper = Parser(plant, "gripper").AddModelsFromString(
            make_gripper_sdf(self.params), "sdf")[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("gripper_base", self.gripper), X_WB)
        self.extra = add_bodies(self) if add_bodies is not None else None
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
        plant.Finalize()
        self.sensors = {}
        for k, side in enumerate(("left", "right")):
            kw = dict(sensor_kw or {})
            if "seed" in kw:
                kw["seed"] = kw["seed"] + 7919 * k
            sensor = self.builder.AddSystem(GelSightSensor(plant, side, self.gel,
                                                           gripper_instance=self.gripper, **kw))
            self.builder.Connect(plant.get_contact_results_output_port(),
                                 sensor.get_contact_results_input_port())
            self.builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
            self.sensors[side] = sensor
        self.actuator_joint_names = [plant.get_joint_actuator(i).joint().name()
                                     for i in plant.GetJointActuatorIndices(self.gripper)]
        self.finger_mask = np.array([n.endswith("_finger_joint") for n in self.actuator_joint_names],
                                    dtype=float)
        self.diagram = None

    def X_WS(self, side: str, q: float) -> RigidTransform:
        return X_WB @ _X_BS(side, q, self.params.finger_length)

    def build(self, fix_gripper_inputs: bool = True):
        self.diagram = self.builder.Build()
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        if fix_gripper_inputs:
            self.plant.get_actuation_input_port(self.gripper).FixValue(
                self.plant_context, np.zeros(len(self.actuator_joint_names)))
            port = self.plant.get_desired_state_input_port(self.gripper)
            port.FixValue(self.plant_context, np.zeros(port.size()))
        return self

    def hold_fingers(self, q: float):
        for side in ("left", "right"):
            self.plant.GetJointByName(f"{side}_finger_joint", self.gripper).set_translation(
                self.plant_context, q)
        self.plant.GetJointByName("left_finger_joint", self.gripper).Lock(self.plant_context)

    def markers(self, side: str) -> np.ndarray:
        s = self.sensors[side]
        return s.get_markers_output_port().Eval(s.GetMyContextFromRoot(self.context)).reshape(-1, 3)

    def pressure(self, side: str) -> np.ndarray:
        s = self.sensors[side]
        return s.get_pressure_output_port().Eval(s.GetMyContextFromRoot(self.context))

    def X_GS(self, side: str) -> RigidTransform:
        s = self.sensors[side]
        return s.get_X_GS_output_port().Eval(s.GetMyContextFromRoot(self.context))


# ----------------------------------------------------------------------------------------------
# 1. Press: a welded flat indenter at a known depth
# ----------------------------------------------------------------------------------------------

Q_PRESS = 0.02  # finger opening during the press tests, m
EDGE = 0.0015   # indenter edge: halfway between two marker rows/columns, m


def _indenter_box_in_S(d: float, cover: str):
    """(X_SI, Box, covered(y, z) predicate): a 10 mm thick plate whose face lies at S x = d.

    S x points into the gel, so the plate sits on the grasp side (x < d) and overlaps the gel
    layer 0 ≤ x ≤ d. It extends well past the pad on its open sides.
    """
    t, far = 0.010, 0.020
    if cover == "rows_high":  # S z > EDGE: marker rows 4..6
        lo_y, hi_y, lo_z, hi_z = -far, far, EDGE, far
    elif cover == "cols_low":  # S y < -EDGE: marker columns 0..2
        lo_y, hi_y, lo_z, hi_z = -far, -EDGE, -far, far
    else:
        raise ValueError(cover)
    X_SI = RigidTransform([d - t / 2, (lo_y + hi_y) / 2, (lo_z + hi_z) / 2])
    shape = Box(t, hi_y - lo_y, hi_z - lo_z)
    return X_SI, shape, (lambda y, z: (lo_y < y < hi_y) and (lo_z < z < hi_z))


@pytest.mark.parametrize("side,d,cover", [
    ("left", 0.0005, "rows_high"),
    ("left", 0.0010, "cols_low"),
    ("right", 0.0010, "rows_high"),
])
def test_press_reads_depth_and_pressure(side, d, cover):
    params = GripperParams()
    gel = params.gel
    X_SI, shape, covered = _indenter_box_in_S(d, cover)

    def add_indenter(rig):
        X_WI = rig.X_WS(side, Q_PRESS) @ X_SI
        rig.plant.RegisterCollisionGeometry(rig.plant.world_body(), X_WI, shape, "indenter",
                                            rigid_hydroelastic_properties(gel.mu))

    rig = Rig(params, add_indenter).build()
    rig.hold_fingers(Q_PRESS)
    rig.simulator.AdvanceTo(0.1)

    rest = _analytic_markers(gel)
    mask = np.array([covered(y, z) for _, y, z in rest])
    assert 0 < mask.sum() < len(rest), "indenter must cover part of the grid"
    assert mask.sum() == 3 * 7  # three rows or three columns

    m = rig.markers(side)
    p = rig.pressure(side)
    dn = m[:, 0]
    p_expected = gel.hydroelastic_modulus * d / gel.thickness
    err_dn = np.abs(dn[mask] - d) / d
    err_p = np.abs(p[mask] - p_expected) / p_expected
    print(f"\npress {side} d={d * 1e3:.1f} mm {cover}: max ΔN err {100 * err_dn.max():.3g} %, "
          f"max p err {100 * err_p.max():.3g} % (p_expected {p_expected:.4g} Pa)")
    assert np.all(err_dn < 0.05), dn.reshape(7, 7)
    assert np.all(err_p < 0.05), p.reshape(7, 7)
    assert np.all(np.abs(dn[~mask]) < 1e-5), dn.reshape(7, 7)
    assert np.all(np.abs(p[~mask]) < 1e-3 * p_expected), p.reshape(7, 7)
    # A normal press barely shears the pad (only the indenter's side wall pushes tangentially).
    assert np.abs(m[:, 1:] - rest[:, 1:]).max() < 5e-6
    # The other pad touches nothing.
    other = "right" if side == "left" else "left"
    assert np.all(rig.markers(other)[:, 0] == 0.0)
    assert np.all(rig.pressure(other) == 0.0)


# ----------------------------------------------------------------------------------------------
# 2. Shear and twist: a known wrench on the pad body, no contact
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("side,F_S,tau_x", [
    ("left", (0.0, 2.0, 0.0), 0.0),
    ("left", (0.0, 0.0, 2.0), 0.0),
    ("left", (0.0, 0.0, 0.0), 0.005),
    ("right", (0.0, -2.0, 0.0), 0.0),
    ("right", (0.0, 0.0, 2.0), 0.0),
    ("right", (0.0, 0.0, 0.0), -0.005),
])
def test_shear_and_twist_follow_gel_stiffness(side, F_S, tau_x):
    params = GripperParams()
    gel = params.gel
    q = 0.02
    rig = Rig(params).build()
    rig.hold_fingers(q)
    R_WS = rig.X_WS(side, q).rotation()
    pad = rig.plant.GetBodyByName(f"{side}_pad", rig.gripper)
    force = ExternallyAppliedSpatialForce()
    force.body_index = pad.index()
    force.p_BoBq_B = np.zeros(3)  # pad origin = centre of the gel face
    force.F_Bq_W = SpatialForce(R_WS @ np.array([tau_x, 0.0, 0.0]), R_WS @ np.asarray(F_S))
    rig.plant.get_applied_spatial_force_input_port().FixValue(rig.plant_context, [force])
    rig.simulator.AdvanceTo(0.3)

    rest = _analytic_markers(gel)
    theta = tau_x / _k_theta(gel)
    R = RotationMatrix.MakeXRotation(theta).matrix()
    expected = rest @ R.T - rest + np.asarray(F_S) / gel.shear_stiffness
    disp = rig.markers(side) - rest
    assert np.all(disp[:, 0] == 0.0)  # no contact: no normal deformation
    err = np.linalg.norm(disp[:, 1:] - expected[:, 1:], axis=1)
    scale = np.linalg.norm(expected[:, 1:], axis=1)
    print(f"\nshear {side} F_S={F_S} tau={tau_x}: max rel err "
          f"{100 * (err.max() / scale.max()):.3g} % (max |expected| {scale.max() * 1e6:.1f} µm)")
    moving = scale > 0.1 * scale.max()
    assert np.all(err[moving] <= 0.05 * scale[moving])
    assert np.all(err <= 0.05 * scale.max())
    # The other pad stays at rest.
    other = "right" if side == "left" else "left"
    np.testing.assert_allclose(rig.markers(other), rest, atol=1e-9)


# ----------------------------------------------------------------------------------------------
# 3. Slip: a block squeezed by both pads, loaded tangentially until the friction gives way
# ----------------------------------------------------------------------------------------------

SLIP_FN = 6.0          # grasp force per pad, N
SLIP_T_SQUEEZE = 0.2   # squeeze ramp, s
SLIP_T_LOAD = 0.3      # load ramp start, s
SLIP_RATE = 10.0       # tangential load rate, N/s
SLIP_V_ONSET = 1e-3    # slip onset: block-vs-pad sliding speed first above 1 mm/s
# (stuck creep under SAP's regularised friction is ≤ 0.3 mm/s below 0.99·2μF_n)


def test_slip_onset_matches_coulomb_limit():
    params = GripperParams()
    gel = params.gel
    mu = gel.mu  # block gets the same μ, so Drake's combined 2μ1μ2/(μ1+μ2) = μ
    thickness, block_len = 0.020, 0.12
    L = params.finger_length
    limit = 2.0 * mu * SLIP_FN
    load_max = 1.15 * limit
    t_end = SLIP_T_LOAD + load_max / SLIP_RATE
    R_WB = X_WB.rotation().matrix()
    z_W = R_WB[:, 2]  # S z of both pads = B z: the block's sliding axis

    def add_block(rig):
        plant = rig.plant
        inst = plant.AddModelInstance("block")
        body = plant.AddRigidBody("block", inst, SpatialInertia.SolidBoxWithMass(
            0.2, thickness, 0.04, block_len))
        plant.RegisterCollisionGeometry(body, RigidTransform(), Box(thickness, 0.04, block_len),
                                        "block", rigid_hydroelastic_properties(mu))
        # Block frame = G (centred between the pads), sliding along G z = S z.
        frame = plant.AddFrame(FixedOffsetFrame("block_rail", plant.world_frame(),
                                                X_WB @ RigidTransform([0, 0, L])))
        joint = plant.AddJoint(PrismaticJoint("block_z", frame, body.body_frame(), [0, 0, 1]))
        plant.AddJointActuator("block_load", joint)
        return inst, body

    rig = Rig(params, add_block)
    plant, builder = rig.plant, rig.builder
    block_inst, block = rig.extra
    n_u = len(rig.actuator_joint_names)

    def u(t):
        squeeze = -SLIP_FN * min(t / SLIP_T_SQUEEZE, 1.0) * rig.finger_mask
        load = float(np.clip((t - SLIP_T_LOAD) * SLIP_RATE, 0.0, load_max))
        return np.concatenate([squeeze, [load]])

    breaks = [0.0, SLIP_T_SQUEEZE, SLIP_T_LOAD, t_end]
    traj = PiecewisePolynomial.FirstOrderHold(breaks, np.column_stack([u(t) for t in breaks]))
    source = builder.AddSystem(TrajectorySource(traj))
    demux = builder.AddSystem(Demultiplexer([n_u, 1]))
    builder.Connect(source.get_output_port(), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), plant.get_actuation_input_port(rig.gripper))
    builder.Connect(demux.get_output_port(1), plant.get_actuation_input_port(block_inst))
    zero = builder.AddSystem(ConstantVectorSource(
        np.zeros(plant.get_desired_state_input_port(rig.gripper).size())))
    builder.Connect(zero.get_output_port(), plant.get_desired_state_input_port(rig.gripper))
    rig.build(fix_gripper_inputs=False)
    pc = rig.plant_context
    for side in ("left", "right"):  # 1 mm gap each side
        plant.GetJointByName(f"{side}_finger_joint", rig.gripper).set_translation(
            pc, thickness / 2 + 0.001)

    pads = [plant.GetBodyByName(f"{s}_pad", rig.gripper) for s in ("left", "right")]
    rest = _analytic_markers(gel)
    t_log, load_log, rel_log, shear_log, dn_log = [], [], [], [], []
    n_steps = int(round(t_end / DT))
    for k in range(1, n_steps + 1):
        t = k * DT
        rig.simulator.AdvanceTo(t)
        p_block = plant.EvalBodyPoseInWorld(pc, block).translation()
        rel = [float((p_block - plant.EvalBodyPoseInWorld(pc, pad).translation()) @ z_W)
               for pad in pads]
        mk = [rig.markers(s) for s in ("left", "right")]
        t_log.append(t)
        load_log.append(u(t)[-1])
        rel_log.append(rel)
        shear_log.append([float(np.mean(m[:, 2] - rest[:, 2])) for m in mk])
        dn_log.append([float(np.mean(m[:, 0])) for m in mk])
    t_log, load_log = np.array(t_log), np.array(load_log)
    rel_log, shear_log, dn_log = np.array(rel_log), np.array(shear_log), np.array(dn_log)

    i_load = int(np.searchsorted(t_log, SLIP_T_LOAD - 1e-9))
    slip = rel_log - rel_log[i_load]          # block slip relative to each pad, from load start
    vel = np.gradient(rel_log, t_log, axis=0)  # relative sliding speed
    loading = t_log >= SLIP_T_LOAD

    # Grasp settled: both pads indented by ≈ F_n·H/(E·A) (flat full-pad contact).
    dn_expected = SLIP_FN * gel.thickness / (gel.hydroelastic_modulus * gel.width * gel.length)
    np.testing.assert_allclose(dn_log[i_load], dn_expected, rtol=0.10)

    # Stuck below 0.9·2μF_n.
    stuck = loading & (load_log < 0.9 * limit)
    max_stuck_slip = np.abs(slip[stuck]).max()
    assert max_stuck_slip < 2e-4, max_stuck_slip
    # While stuck the pads carry the load equally: shear = load/(2 k_s).
    # (The marker state is up to 10 ms old: ≤ 0.1 N of load lag, 2 % here.)
    i_half = int(np.argmin(np.abs(load_log - 0.5 * limit)))
    np.testing.assert_allclose(shear_log[i_half], load_log[i_half] / (2 * gel.shear_stiffness),
                               rtol=0.05)

    # Onset: first time either pad's relative sliding speed exceeds SLIP_V_ONSET.
    onset_candidates = np.nonzero(loading & (np.abs(vel).max(axis=1) > SLIP_V_ONSET))[0]
    assert len(onset_candidates) > 0, "the block never slipped"
    i_onset = int(onset_candidates[0])
    onset_load = load_log[i_onset]
    print(f"\nslip: 2μF_n = {limit:.3f} N, onset load = {onset_load:.3f} N "
          f"({100 * (onset_load / limit - 1):+.2f} %), max stuck slip {max_stuck_slip * 1e3:.3f} mm, "
          f"ΔN {dn_log[i_load] * 1e3} mm vs {dn_expected * 1e3:.4f} mm")
    assert abs(onset_load - limit) <= 0.10 * limit

    # Shear reading just before slip ≈ μ·F_n/k_s on each pad.
    shear_before = shear_log[i_onset - 1]
    shear_expected = mu * SLIP_FN / gel.shear_stiffness
    print(f"slip: shear before onset {shear_before * 1e3} mm vs μF_n/k_s = {shear_expected * 1e3:.4f} mm")
    np.testing.assert_allclose(shear_before, shear_expected, rtol=0.10)

    # Slides above 1.1·2μF_n: relative motion keeps growing, by > 2 mm before the end.
    over = load_log > 1.1 * limit
    assert over.any()
    i_over = int(np.nonzero(over)[0][0])
    growth = slip[-1] - slip[i_over]
    print(f"slip: growth after 1.1·2μF_n {growth * 1e3} mm, total {slip[-1] * 1e3} mm")
    assert np.all(growth > 2e-3), growth
    assert np.all(np.diff(slip[i_over:], axis=0) > 0)
    assert np.all(slip[-1] > 2e-3)


# ----------------------------------------------------------------------------------------------
# 4. Marker order and frames, no contact
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("q", [0.0, 0.012, 0.035])
def test_rest_markers_and_sensor_frames(q):
    params = GripperParams()
    gel = params.gel
    rig = Rig(params).build()
    rig.hold_fingers(q)
    rig.simulator.Initialize()
    rest = _analytic_markers(gel)
    np.testing.assert_array_equal(gel.marker_positions(), rest)
    for t in (0.0, 0.05):
        rig.simulator.AdvanceTo(t)
        for side in ("left", "right"):
            m = rig.markers(side)
            assert m.shape == (gel.marker_rows * gel.marker_cols, 3)
            np.testing.assert_allclose(m, rest, rtol=0, atol=1e-12)
            assert np.all(m[:, 0] == 0.0)
            assert np.all(rig.pressure(side) == 0.0)
        X_left, X_right = rig.X_GS("left"), rig.X_GS("right")
        np.testing.assert_allclose(X_left.translation(), [q, 0, 0], atol=1e-12)
        np.testing.assert_allclose(X_left.rotation().matrix(), np.eye(3), atol=1e-12)
        np.testing.assert_allclose(X_right.translation(), [-q, 0, 0], atol=1e-12)
        np.testing.assert_allclose(X_right.rotation().matrix(),
                                   RotationMatrix.MakeZRotation(math.pi).matrix(), atol=1e-12)
    # S x is the inward normal: from each pad's S, G lies at negative x (in front of the gel).
    for side in ("left", "right"):
        p_SG = rig.X_GS(side).inverse().translation()
        np.testing.assert_allclose(p_SG, [-q, 0, 0], atol=1e-12)


# ----------------------------------------------------------------------------------------------
# 5. Noise
# ----------------------------------------------------------------------------------------------

NOISE = 1e-4


def _noisy_run(seed: int, t_end: float = 0.5, period: float = 0.01) -> np.ndarray:
    """Markers of both pads at each sensor tick (ticks, side, n, 3), no contact."""
    rig = Rig(sensor_kw=dict(noise_std=NOISE, seed=seed, period=period)).build()
    rig.hold_fingers(0.02)
    out = []
    n = int(round(t_end / period))
    for k in range(1, n + 1):
        rig.simulator.AdvanceTo(k * period)
        out.append([rig.markers("left"), rig.markers("right")])
    return np.array(out)


def test_noise_is_deterministic_and_has_the_right_std():
    rest = _analytic_markers(GelParams())
    a = _noisy_run(seed=11)
    b = _noisy_run(seed=11)
    np.testing.assert_array_equal(a, b)
    noise = a - rest[None, None]
    std = noise.std()
    print(f"\nnoise: sample std {std:.4e} over {noise.size} samples (target {NOISE:.1e})")
    assert abs(std - NOISE) < 0.10 * NOISE
    assert abs(noise.mean()) < 1e-5
    # Fresh noise each tick, independent per side and per seed.
    assert not np.any(np.all(noise[1:] == noise[:-1], axis=(1, 2, 3)))
    assert not np.allclose(noise[:, 0], noise[:, 1])
    c = _noisy_run(seed=12, t_end=0.05)
    assert not np.allclose(c, a[: len(c)])


def test_sensor_rejects_bad_arguments():
    rig = Rig()
    with pytest.raises(ValueError):
        GelSightSensor(rig.plant, "left", rig.gel, noise_std=-1.0, gripper_instance=rig.gripper)
    with pytest.raises(ValueError):
        GelSightSensor(rig.plant, "middle", rig.gel, gripper_instance=rig.gripper)


def _dropout_run(dropout: float, seed: int = 11, t_end: float = 0.2, period: float = 0.01):
    rig = Rig(sensor_kw=dict(noise_std=NOISE, seed=seed, period=period, dropout=dropout)).build()
    rig.hold_fingers(0.02)
    out, press = [], []
    for k in range(1, int(round(t_end / period)) + 1):
        rig.simulator.AdvanceTo(k * period)
        out.append([rig.markers("left"), rig.markers("right")])
        press.append([rig.pressure("left"), rig.pressure("right")])
    return np.array(out), np.array(press)


def test_dropout_reports_a_fraction_of_markers_missing_each_frame():
    m, p = _dropout_run(0.2)
    lost = np.any(np.isnan(m), axis=3)  # (ticks, side, n)
    assert np.array_equal(lost, np.all(np.isnan(m), axis=3))  # a lost marker loses all three
    assert np.array_equal(lost, np.isnan(p))  # and its pressure
    assert abs(lost.mean() - 0.2) < 0.05  # 20 ticks × 2 pads × 49 markers
    assert not np.all(lost[1:] == lost[:-1], axis=(1, 2)).any()  # drawn anew every frame
    again, _ = _dropout_run(0.2)
    np.testing.assert_array_equal(np.isnan(again), np.isnan(m))  # reproducible from the seed
    # Its own random stream: the markers it keeps carry exactly the noise they had without it.
    clean, _ = _dropout_run(0.0)
    np.testing.assert_array_equal(m[~np.isnan(m)], clean[~np.isnan(m)])
    rig = Rig()
    with pytest.raises(ValueError, match="dropout"):
        GelSightSensor(rig.plant, "left", rig.gel, dropout=1.0, gripper_instance=rig.gripper)
