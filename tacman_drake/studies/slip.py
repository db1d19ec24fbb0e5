"""The δ0 slip experiment (§IV-A, Fig. 6) in simulation, and the pure math around it.

The paper sets the no-sliding bound δ0 (eq. delt_0) from an experiment: the gripper squeezes a
slippery Lego piece, the arm pulls back slowly, and for each marker the peak shear displacement
before the piece slips, δ^M, is plotted against that marker's normal deformation ΔN; over
trials at several squeeze forces the points lie on a line δ^M = δ0·ΔN through the origin, and a
value below it (1.5) is chosen for safety.

Pure functions (numpy only; pydrake is imported by :func:`run_slip_trial` alone):

- :func:`fit_delta0` — least-squares line through the origin and its R²;
- :func:`combine_mu` — Drake's friction combination 2μ₁μ₂/(μ₁+μ₂);
- :func:`predicted_delta0` — what the gel physics predicts (tacman_drake/models/gripper/README.md): at
  incipient slip each pad carries μF_n in shear, ΔS = μF_n/k_s, and indents ΔN = F_n/k_n with
  k_n = E·A/H for a flat contact of area A, so ΔS/ΔN = μ·E·A/(H·k_s).

The experiment, :func:`run_slip_trial`, set up by a :class:`SlipTrialParams`. One small SAP plant
(the station's plant config), gravity off so that nothing but the pull loads the contact:

- the gripper (``make_gripper_sdf``, the station's model) is welded to the world; its fingers
  squeeze with a constant effort (ramped over ``squeeze_time``), as in the station;
- the block is a rigid-hydroelastic box centred between the pads on a prismatic joint along the
  pads' S z (= G z, the approach axis). On the drawer that is the pull direction: the gripper
  pulls back along −z_G, i.e. the handle moves along +z_G relative to the gripper. Here the
  gripper stays put and the block is driven along +z_G instead — only relative motion matters,
  and the sensor frames stay fixed;
- the pull is displacement-controlled, like an arm pulling at constant speed: the block's joint
  actuator is a PD (``PdControllerGains``, implicit under SAP) tracking x_d = v·(t − t_pull),
  ẋ_d = v, ten times stiffer than the two pads' shear in parallel (2k_s), so the lag x_d − x
  stays small and nothing but friction limits the load. The paper's piece is held by the table;
  a heavy block (0.5 kg) stands in for it (with 50 g the stored shear sometimes snapped one pad
  loose at onset).

Friction is Drake's Coulomb friction (static = dynamic) between the gel (μ_gel) and the block
(μ_block), combined as 2μ₁μ₂/(μ₁+μ₂). Slip is whatever the SAP contact solver does; this module
only *detects* it afterwards, from ground truth: the **slip onset** is the first sample after the
pull starts at which the block's speed relative to either pad, along the pull, exceeds
``onset_speed`` — by default half the pull speed (2.5 mm/s at 5 mm/s): from then on more of the
pull goes into sliding than into shearing the gel. (SAP regularises stiction, so a stuck contact
creeps; the creep grows with the friction force: 0.6 mm/s while the shear is below 85 % of its
peak and 0.9 mm/s, 17 % of the pull speed, at 90 % of μF_n, at 14 N on μ 0.8 — hence not a lower
threshold. ``SlipTrial.max_stuck_speed`` reports the former.)

What the sensors report (GelSightSensor outputs, sampled every ``sensor_period``, default the
plant step): per marker ΔN = p_SM.x and ΔS = ‖p_SM.yz − C_0.yz‖ with C_0 the reading before
contact (t = 0), as in §III-C. Contact markers are those with ΔN ≥ ``contact_fraction`` × the
pad's deepest ΔN at onset (the fraction of :func:`tacman_drake.contact.adaptive_epsilon`,
without its 0.25 mm floor, which a light squeeze does not reach). For each contact marker,
δ^M = the peak of its ΔS from the start of the pull up to onset (the paper's "peak shear
displacement"), and ΔN its reading at onset — both read up to the last sample before the onset
sample, the last one that shows the block held (``SlipTrial.peak_index``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tacman_drake.gripper import GelParams, GripperParams, make_gripper_sdf
from tacman_drake.validation import check_nonnegative, check_positive, check_positive_fields, check_real

PAPER_DELTA0 = 1.5
"""The paper's chosen δ0 (Table I), dimensionless."""

SIDES = ("left", "right")


# ----------------------------------------------------------------------------------------------
# Pure math
# ----------------------------------------------------------------------------------------------

def fit_delta0(dN, dM) -> tuple[float, float]:
    """Least-squares line through the origin δ^M = δ0·ΔN; returns (δ0, R²).

    δ0 = Σ ΔN·δ^M / Σ ΔN² minimises Σ (δ^M − δ0·ΔN)². R² = 1 − SS_res/SS_tot with
    SS_res = Σ (δ^M − δ0·ΔN)² and SS_tot = Σ (δ^M − mean δ^M)², i.e. measured against the
    horizontal line at the mean (the usual definition; for a line forced through the origin it
    can be negative when the line fits worse than the mean). Exact data gives R² = 1; if all δ^M
    are equal (SS_tot = 0) R² is 1 for an exact fit and −inf otherwise.

    ``dN``, ``dM``: matching 1-D arrays (any consistent unit; δ0 is their ratio).
    Raises ValueError for empty or mismatched input, non-finite values or Σ ΔN² = 0.
    """
    x = np.asarray(dN, dtype=float).ravel()
    y = np.asarray(dM, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"dN and dM must have the same length, got {x.size} and {y.size}")
    if x.size == 0:
        raise ValueError("fit_delta0 needs at least one point")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("fit_delta0: dN and dM must be finite")
    sxx = float(np.dot(x, x))
    if sxx <= 0.0:
        raise ValueError("fit_delta0: all ΔN are zero")
    delta0 = float(np.dot(x, y)) / sxx
    ss_res = float(np.sum((y - delta0 * x) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    if ss_tot == 0.0:
        r2 = 1.0 if ss_res == 0.0 else -math.inf
    else:
        r2 = 1.0 - ss_res / ss_tot
    return delta0, float(r2)


def combine_mu(mu1: float, mu2: float) -> float:
    """Drake's combined Coulomb coefficient of two surfaces: 2μ₁μ₂/(μ₁+μ₂) (0 if both are 0)."""
    if mu1 < 0 or mu2 < 0:
        raise ValueError(f"friction coefficients must be >= 0, got {mu1}, {mu2}")
    if mu1 + mu2 == 0:
        return 0.0
    return 2.0 * mu1 * mu2 / (mu1 + mu2)


def predicted_delta0(gel: GelParams, mu_combined: float, contact_area: float) -> float:
    """ΔS/ΔN at incipient slip for a flat contact of area A (m²): μ·E·A/(H·k_s), dimensionless
    (a ``distributed`` pad: μ·E/G, its cells' ratio).

    μ is the *combined* pad–object coefficient (:func:`combine_mu`); E, H and k_s are the gel's
    hydroelastic modulus, thickness and shear stiffness. (``GelParams.slip_ratio`` is the same
    formula with the gel's own μ, i.e. for an object of the same μ.)
    """
    if not contact_area > 0:
        raise ValueError(f"contact_area must be > 0, got {contact_area}")
    if gel.distributed:
        # Each contact cell: k_n = E·A_c/H, k_f = G·A_c/H, so ΔS/ΔN at slip = μ·E/G for any area
        # (the cells' own ratio; the markers read the layer's response to them).
        return float(mu_combined * gel.hydroelastic_modulus / gel.shear_modulus)
    k_n = gel.hydroelastic_modulus * contact_area / gel.thickness
    return float(mu_combined * k_n / gel.shear_stiffness)


def contact_area_of(gel: GelParams, block_size: Sequence[float]) -> float:
    """Flat contact area of a centred block (depth along S z, width along S y, …) on the pad, m²."""
    depth, width = float(block_size[0]), float(block_size[1])
    return min(depth, gel.length) * min(width, gel.width)


# ----------------------------------------------------------------------------------------------
# The trial
# ----------------------------------------------------------------------------------------------

@dataclass
class SlipTrialParams:
    """One squeeze-and-pull trial's set-up (:func:`run_slip_trial`; the rig is the module
    docstring's): everything but ``grasp_force`` has a default, the drawer's bar on the station's
    gripper, gel and plant step. A field left ``None`` takes the default its docstring names when
    the trial runs. :meth:`validate` raises ValueError naming the field
    (``SlipTrialParams.block_mu must be …``); :func:`run_slip_trial` calls it.
    """

    grasp_force: float
    """Commanded squeeze of each pad, N; in (0, ``gripper.max_force``]."""
    gel: GelParams | None = None
    """The pads; replaces ``gripper.gel`` when given (None: ``gripper.gel``)."""
    gripper: GripperParams = field(default_factory=GripperParams)
    """The gripper (the trial runs on a copy; its gel is replaced by ``gel`` when that is given)."""
    block_mu: float = 0.4
    """Coulomb coefficient of the block (static = dynamic), dimensionless; Drake combines it with
    ``gel.mu``. The default 0.4 makes the combined μ 0.53, clearly below the handle's 0.8."""
    block_size: tuple[float, float, float] = (0.015, 0.024, 0.020)
    """(depth along the pull = S z, width along S y, height along the closing axis), m. The
    default is the drawer's bar as the pad sees it: 15 mm deep along the pull and as wide as the
    24 mm pad (the 120 mm bar overhangs it), so A = 15 × 24 mm; its pinched height does not
    matter. (A block wider than the pad made SAP fail to converge more often.)"""
    block_mass: float = 0.5
    """Mass of the block, kg (heavy: it stands in for the paper's piece held by the table)."""
    pull_speed: float = 0.005
    """Speed of the pull target, m/s."""
    pull_stiffness: float | None = None
    """PD stiffness of the pull, N/m (None: 20·k_s, ten times the pads' 2k_s); critically damped
    on ``block_mass``."""
    onset_speed: float | None = None
    """Relative-speed threshold of slip onset, m/s (None: ``pull_speed``/2)."""
    time_step: float | None = None
    """Plant step, s (None: ``plant_config``'s, by default the station's,
    ``Scenario().plant_config.time_step``)."""
    plant_config: object | None = None
    """A pydrake ``MultibodyPlantConfig`` to use instead of the station's (None); its time step is
    replaced by ``time_step`` when that is given. The trial runs on a copy."""
    sensor_period: float | None = None
    """GelSightSensor period, s (None: the plant step: 333 Hz at 3 ms, which resolves the shear to
    pull_speed·period = 15 µm)."""
    squeeze_time: float = 0.2
    """The squeeze ramps up from 0 over this time, s."""
    settle_time: float = 0.2
    """Hold after the ramp before the pull starts, s."""
    gap: float = 0.001
    """Initial gap between each pad face and the block, m."""
    simulation_time: float = 3.0
    """Cap on the simulated time, s."""
    post_onset_time: float = 0.15
    """Keep simulating this long after onset (to show the slide), s."""
    contact_fraction: float = 0.5
    """Contact markers have ΔN ≥ this × the pad's deepest ΔN at onset, dimensionless, in [0, 1]."""

    def resolved_gripper(self) -> GripperParams:
        """A copy of ``gripper`` carrying ``gel`` (when given): the gripper the trial runs."""
        gp = dataclasses.replace(self.gripper)
        if self.gel is not None:
            gp.gel = self.gel
        return gp

    def validate(self) -> None:
        """Raises ValueError naming the offending ``SlipTrialParams.`` field (or the gripper's,
        ``gripper.…``)."""
        gp = self.resolved_gripper()
        gp.validate()
        P = "SlipTrialParams."
        if not 0 < check_real(P + "grasp_force", self.grasp_force) <= gp.max_force:
            raise ValueError(f"{P}grasp_force must be in (0, gripper.max_force = "
                             f"{gp.max_force}] N, got {self.grasp_force}")
        check_positive_fields(self, P, ("block_mass", "pull_speed", "squeeze_time", "simulation_time"))
        for name in ("time_step", "sensor_period", "pull_stiffness", "onset_speed"):  # None: a default
            if getattr(self, name) is not None:
                check_positive(P + name, getattr(self, name))
        for name in ("block_mu", "settle_time", "gap", "post_onset_time"):
            check_nonnegative(P + name, getattr(self, name))
        if not 0 <= check_real(P + "contact_fraction", self.contact_fraction) <= 1:
            raise ValueError(f"{P}contact_fraction must be in [0, 1], got {self.contact_fraction}")
        size = tuple(self.block_size)
        if len(size) != 3:
            raise ValueError(f"{P}block_size must be three lengths > 0 (m), got {size}")
        for k, x in enumerate(size):
            check_positive(f"{P}block_size[{k}]", x)
        if self.time_step is None and self.plant_config is not None:
            check_positive(P + "plant_config.time_step", self.plant_config.time_step)


class PullTrial:
    """What a pull-to-slip trial's time series says about its onset: needs ``t`` (s), ``t_pull``
    (s, the pull's start) and ``onset_index`` (−1: no slip), and its arrays round-trip through
    ``np.savez`` (a dataclass subclass). Shared by :class:`SlipTrial` and
    :class:`tacman_drake.studies.fem_slip.FemSlipTrial`."""

    @property
    def slipped(self) -> bool:
        return self.onset_index >= 0

    @property
    def onset_time(self) -> float:
        """Time of slip onset after the pull started, s (NaN if none)."""
        return float(self.t[self.onset_index] - self.t_pull) if self.slipped else math.nan

    @property
    def pull_index(self) -> int:
        """First sample of the pull."""
        return int(np.searchsorted(self.t, self.t_pull - 1e-9))

    def to_arrays(self, prefix: str = "") -> dict:
        """(A dataclass's) flat dict of numpy arrays for ``np.savez`` (keys ``prefix + field name``)."""
        return {prefix + f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_arrays(cls, data, prefix: str = "") -> PullTrial:
        kw = {}
        for f in dataclasses.fields(cls):
            v = np.asarray(data[prefix + f.name])
            kw[f.name] = v if v.ndim > 0 else v.item()
        kw["onset_index"] = int(kw["onset_index"])
        return cls(**kw)


@dataclass
class SlipTrial(PullTrial):
    """One squeeze-and-pull trial (:func:`run_slip_trial`).

    Arrays over samples have length T (sensor samples, ``t`` ascending); per-marker arrays are
    (…, 2, n): pad 0 = left, 1 = right, n = rows·cols markers. Lengths in m, forces in N, times
    in s; ``t`` is simulation time and the pull starts at ``t_pull``. ``to_arrays`` /
    ``from_arrays`` round-trip it through ``np.savez``.
    """

    grasp_force: float
    """Commanded squeeze of each pad, N."""
    block_mu: float
    gel_mu: float
    mu_combined: float
    """Drake's combined coefficient, :func:`combine_mu`."""
    block_size: np.ndarray
    """(depth along the pull, width, height along the closing axis), m."""
    contact_area: float
    """Nominal flat contact area A = depth × min(width, pad width), m²."""
    delta0_predicted: float
    """μ·E·A/(H·k_s) for this trial (:func:`predicted_delta0`)."""
    pull_speed: float
    onset_speed: float
    t_pull: float
    time_step: float
    sensor_period: float
    t: np.ndarray
    """(T,) sample times."""
    dN: np.ndarray
    """(T, 2, n) normal deformation p_SM.x per marker (GelSightSensor)."""
    dS: np.ndarray
    """(T, 2, n) shear ‖p_SM.yz − C_0.yz‖ per marker (GelSightSensor)."""
    slip: np.ndarray
    """(T, 2) ground truth: block position minus pad position along the pull, from its value at
    the start of the pull (≈ 0 while stuck; positive = the block slid forward on the pad)."""
    rel_speed: np.ndarray
    """(T, 2) ground truth: block speed minus pad speed along the pull."""
    pad_shear: np.ndarray
    """(T, 2) ground truth: each pad's shear-z joint deflection (along the pull)."""
    pull_target: np.ndarray
    """(T,) commanded block displacement x_d."""
    normal_force: np.ndarray
    """(T, 2) the contact solver's force on each pad along its normal S x, N."""
    friction_force: np.ndarray
    """(T, 2) the contact solver's force on each pad along the pull, N."""
    markers_rest: np.ndarray
    """(n, 3) undeformed p_SM."""
    onset_index: int = -1
    """Index in ``t`` of slip onset (−1: no slip before the time cap)."""
    contact: np.ndarray = field(default_factory=lambda: np.zeros((2, 0), bool))
    """(2, n) contact markers at onset (at ``peak_index``)."""
    wall_time: float = 0.0


    @property
    def peak_index(self) -> int:
        """Last sample whose sensor reading shows the block still held: δ^M and ΔN are read up
        to here.

        The onset sample is the first one already sliding (and when a squeeze lets go with a
        jerk, its ΔN and ΔS are those of the jerk), so the last held state is the one before
        it. The GelSightSensor's outputs are state, and Drake runs a periodic update at the
        start of the step that leaves its time: with the sensor at the plant step (the
        default) the reading at sample k shows the same plant state as the ground truth at
        sample k (``dS`` equals ``pad_shear``; tests/test_slip.py checks it). A slower sensor's
        reading at sample k shows the physics of sample k − 1 (one sensor period earlier), so
        the last held state is then read at the onset sample.
        """
        if not self.slipped:
            return -1
        lag = 0 if self.sensor_period <= self.time_step * (1 + 1e-9) else 1
        return max(self.pull_index, min(self.onset_index - 1 + lag, len(self.t) - 1))

    def _need_slip(self):
        if not self.slipped:
            raise ValueError(f"the trial at {self.grasp_force} N did not slip before "
                             f"t = {self.t[-1]:.3f} s")

    @property
    def dN_onset(self) -> np.ndarray:
        """ΔN of the contact markers at onset — at ``peak_index``, the last held sample — (left
        pad's, then right pad's), m."""
        self._need_slip()
        return self.dN[self.peak_index][self.contact]

    @property
    def dM(self) -> np.ndarray:
        """δ^M of the contact markers (same order as ``dN_onset``): the peak of ΔS over the
        samples from the start of the pull to ``peak_index``, m."""
        self._need_slip()
        return self.dS[self.pull_index : self.peak_index + 1].max(axis=0)[self.contact]

    @property
    def ratio(self) -> np.ndarray:
        """(T,) observed ΔS/ΔN: per pad (mean ΔS)/(mean ΔN) over its contact markers, the larger
        of the two pads (NaN where ΔN ≤ 0 or before contact is defined)."""
        out = np.full(len(self.t), np.nan)
        for p in range(2):
            m = self.contact[p]
            if not np.any(m):
                continue
            dn = self.dN[:, p, m].mean(axis=1)
            ds = self.dS[:, p, m].mean(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(dn > 0, ds / np.where(dn > 0, dn, 1.0), np.nan)
            out = np.fmax(out, r)
        return out

    def _stuck_end(self) -> int:
        """First sample of the pull at which the mean ΔS of the contact markers reaches 85 % of
        its peak (δ^M): before it the contact is clearly stuck."""
        k0 = self.pull_index
        ds = np.array([self.dS[:, p, self.contact[p]].mean(axis=1) for p in range(2)]).max(axis=0)
        peak = ds[k0 : self.peak_index + 1].max()
        above = np.nonzero(ds[k0:] >= 0.85 * peak)[0]
        return k0 + int(above[0]) if len(above) else self.peak_index

    @property
    def max_stuck_speed(self) -> float:
        """Largest |relative speed| while the shear is below 85 % of its peak (stiction creep), m/s."""
        self._need_slip()
        k0, k1 = self.pull_index, self._stuck_end()
        return float(np.abs(self.rel_speed[k0:k1]).max()) if k1 > k0 else 0.0

    @property
    def max_stuck_slip(self) -> float:
        """Largest |slip| while the shear is below 85 % of its peak, m."""
        self._need_slip()
        k0, k1 = self.pull_index, self._stuck_end()
        return float(np.abs(self.slip[k0:k1]).max()) if k1 > k0 else 0.0

    def summary(self) -> dict:
        """The trial's scalars (SI units)."""
        if not self.slipped:
            return {"grasp_force": self.grasp_force, "slipped": False}
        i = self.peak_index
        dn, dm = self.dN_onset, self.dM
        return {
            "grasp_force": self.grasp_force,
            "slipped": True,
            "onset_time": self.onset_time,
            "n_markers": int(dn.size),
            "dN_mean": float(dn.mean()),
            "dM_mean": float(dm.mean()),
            "ratio": float(dm.mean() / dn.mean()),
            "delta0_predicted": self.delta0_predicted,
            # The solver's forces alternate step to step by a few % at 12–14 N (a period-2
            # ripple the pads' positions do not show); average the last pair of samples.
            "normal_force": float(self.normal_force[max(i - 1, 0) : i + 1].mean()),
            "friction_force": float(np.abs(self.friction_force[max(i - 1, 0) : i + 1]).mean()),
            "max_stuck_speed": self.max_stuck_speed,
            "max_stuck_slip": self.max_stuck_slip,
            "wall_time": self.wall_time,
        }



def run_slip_trial(params: SlipTrialParams) -> SlipTrial:
    """Squeezes a block with ``params.grasp_force`` (N per pad), pulls it at ``params.pull_speed``
    and records the markers until it slips; see the module docstring for the rig and
    :class:`SlipTrialParams` for the set-up.

    Raises ValueError for a bad ``params`` (:meth:`SlipTrialParams.validate`, before anything is
    built) and RuntimeError (from Drake) if the SAP solver fails to converge.
    """
    if not isinstance(params, SlipTrialParams):
        raise TypeError(f"run_slip_trial takes a SlipTrialParams, e.g. SlipTrialParams(grasp_force=8.0), "
                        f"got {type(params).__name__}")
    params.validate()

    import time

    from pydrake.geometry import Box
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant
    from pydrake.multibody.tree import (
        FixedOffsetFrame,
        PdControllerGains,
        PrismaticJoint,
        SpatialInertia,
    )
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from tacman_drake.proximity import rigid_hydroelastic_properties
    from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from tacman_drake.scenario import Scenario
    from tacman_drake.sensor import GelSightSensor

    wall0 = time.perf_counter()
    gp = params.resolved_gripper()
    gel = gp.gel
    # The fields the rig below reads more than once.
    grasp_force, block_mu, block_size = params.grasp_force, params.block_mu, params.block_size
    block_mass, squeeze_time, gap = params.block_mass, params.squeeze_time, params.gap
    pull_stiffness, onset_speed = params.pull_stiffness, params.onset_speed
    config = Scenario().plant_config  # a fresh MultibodyPlantConfig: the station's settings
    if params.plant_config is not None:
        config = copy.deepcopy(params.plant_config)
    dt = float(config.time_step if params.time_step is None else params.time_step)
    config.time_step = dt
    period = float(dt if params.sensor_period is None else params.sensor_period)
    v_pull = float(params.pull_speed)
    depth, width, height = (float(x) for x in block_size)
    v_onset = 0.5 * v_pull if onset_speed is None else float(onset_speed)
    k_pull = 20.0 * gel.shear_stiffness if pull_stiffness is None else float(pull_stiffness)
    d_pull = 2.0 * math.sqrt(k_pull * block_mass)
    t_pull = squeeze_time + params.settle_time
    mu_c = combine_mu(gel.mu, block_mu)
    area = contact_area_of(gel, block_size)

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(config, builder)
    grip = Parser(plant, "gripper").AddModelsFromString(make_gripper_sdf(gp), "sdf")[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("gripper_base", grip), RigidTransform())
    X_WG = RigidTransform([0.0, 0.0, gp.finger_length])  # B = W, G is finger_length along z
    z_W = np.array([0.0, 0.0, 1.0])  # the pull: G z = S z of both pads

    block_inst = plant.AddModelInstance("block")
    # Box axes: x = closing axis (height, pinched), y = width, z = depth along the pull.
    block = plant.AddRigidBody("block", block_inst, SpatialInertia.SolidBoxWithMass(
        block_mass, height, width, depth))
    props = rigid_hydroelastic_properties(block_mu, dissipation=10.0)  # SAP adds the pad's 0.01 s
    plant.RegisterCollisionGeometry(block, RigidTransform(), Box(height, width, depth), "block", props)
    rail_frame = plant.AddFrame(FixedOffsetFrame("block_rail", plant.world_frame(), X_WG))
    rail = plant.AddJoint(PrismaticJoint("block_pull", rail_frame, block.body_frame(), z_W))
    plant.AddJointActuator("block_pull", rail).set_controller_gains(PdControllerGains(p=k_pull, d=d_pull))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()

    sensors = []
    for side in SIDES:
        sensor = builder.AddNamedSystem(f"gelsight_{side}", GelSightSensor(
            plant, side, gel, period=period, gripper_instance=grip))
        builder.Connect(plant.get_contact_results_output_port(), sensor.get_contact_results_input_port())
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        sensors.append(sensor)
    # Squeeze: effort on both finger joints (the right one is coupled by drake:mimic), ramped.
    names = [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices(grip)]
    finger = np.array([name.endswith("_finger_joint") for name in names], dtype=float)
    squeeze = PiecewisePolynomial.FirstOrderHold(
        [0.0, squeeze_time, squeeze_time + 1.0],
        np.column_stack([0.0 * finger, -grasp_force * finger, -grasp_force * finger]))
    source = builder.AddSystem(TrajectorySource(squeeze, 0, True))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port(grip))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.get_desired_state_input_port(grip).size())))
    builder.Connect(zero.get_output_port(), plant.get_desired_state_input_port(grip))  # gel at rest
    # Pull: desired (x_d, ẋ_d) of the block joint, x_d = v·(t − t_pull)⁺.
    pull = PiecewisePolynomial.FirstOrderHold([0.0, t_pull, t_pull + 100.0],
                                              np.array([[0.0, 0.0, 100.0 * v_pull]]))
    target = builder.AddSystem(TrajectorySource(pull, 1, True))
    builder.Connect(target.get_output_port(), plant.get_desired_state_input_port(block_inst))
    no_feedforward = builder.AddSystem(ConstantVectorSource(np.zeros(1)))
    builder.Connect(no_feedforward.get_output_port(), plant.get_actuation_input_port(block_inst))
    diagram = builder.Build()

    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(0.0)
    context = simulator.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    for side in SIDES:
        plant.GetJointByName(f"{side}_finger_joint", grip).set_translation(pc, height / 2 + gap)
    sensor_contexts = [s.GetMyContextFromRoot(context) for s in sensors]
    from tacman_drake.gripper import pad_body_names, reference_pad_body_name

    pad_names = [reference_pad_body_name(gel, side) for side in SIDES]  # a distributed pad: its centre cell
    pads = [plant.GetBodyByName(name, grip) for name in pad_names]
    pad_geometries = [set(plant.GetCollisionGeometriesForBody(pad)) for pad in pads]
    cell_bodies = [{int(plant.GetBodyByName(name, grip).index()) for name in pad_body_names(gel, side)}
                   if gel.distributed else set() for side in SIDES]
    shear_z = [plant.GetJointByName(f"{name if gel.distributed else side}_shear_z_joint", grip)
               for name, side in zip(pad_names, SIDES)]
    x_S_W = [plant.GetFrameByName(f"{side}_sensor_frame", grip).CalcPoseInWorld(pc).rotation().matrix()[:, 0]
             for side in SIDES]  # each pad's normal (fingers move along it, so it is constant)
    rest = gel.marker_positions()
    n = len(rest)

    def markers():
        return [s.get_markers_output_port().Eval(c).reshape(n, 3)
                for s, c in zip(sensors, sensor_contexts)]

    simulator.Initialize()
    C0 = [m.copy() for m in markers()]  # the reference before contact (1 mm gap)
    log = {key: [] for key in ("t", "dN", "dS", "pos", "vel", "shear", "Fn", "Ft")}
    onset, k_pull0 = -1, None
    t_stop = float(params.simulation_time)
    k = 0
    while (k + 1) * period <= t_stop + 1e-12:
        k += 1
        t = k * period
        simulator.AdvanceTo(t)
        m = markers()
        p_block = plant.EvalBodyPoseInWorld(pc, block).translation()
        v_block = plant.EvalBodySpatialVelocityInWorld(pc, block).translational()
        pos = [float((p_block - plant.EvalBodyPoseInWorld(pc, pad).translation()) @ z_W) for pad in pads]
        vel = [float((v_block - plant.EvalBodySpatialVelocityInWorld(pc, pad).translational()) @ z_W)
               for pad in pads]
        Fn, Ft = [0.0, 0.0], [0.0, 0.0]
        results = plant.get_contact_results_output_port().Eval(pc)
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            for p in range(2):
                if surface.id_M() in pad_geometries[p] or surface.id_N() in pad_geometries[p]:
                    sign = 1.0 if surface.id_M() in pad_geometries[p] else -1.0  # F_Ac_W acts on M's body
                    F = sign * info.F_Ac_W().translational()
                    Fn[p] += float(F @ x_S_W[p])
                    Ft[p] += float(F @ z_W)
        for i in range(results.num_point_pair_contacts()):  # a distributed pad's cells
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            for p in range(2):
                if a in cell_bodies[p] or b in cell_bodies[p]:
                    F = (1.0 if b in cell_bodies[p] else -1.0) * info.contact_force()  # on B
                    Fn[p] += float(F @ x_S_W[p])
                    Ft[p] += float(F @ z_W)
        log["t"].append(t)
        log["dN"].append([mi[:, 0] for mi in m])
        log["dS"].append([np.linalg.norm(mi[:, 1:] - c0[:, 1:], axis=1) for mi, c0 in zip(m, C0)])
        log["pos"].append(pos)
        log["vel"].append(vel)
        log["shear"].append([joint.get_translation(pc) for joint in shear_z])
        log["Fn"].append(Fn)
        log["Ft"].append(Ft)
        if t >= t_pull - 1e-9:
            if k_pull0 is None:
                k_pull0 = len(log["t"]) - 1
            if onset < 0 and max(abs(vel[0]), abs(vel[1])) > v_onset:
                onset = len(log["t"]) - 1
                t_stop = min(t_stop, t + params.post_onset_time)

    arr = {key: np.asarray(value, dtype=float) for key, value in log.items()}
    pos = arr["pos"]
    slip = pos - pos[k_pull0 if k_pull0 is not None else 0]
    contact = np.zeros((2, n), bool)
    if onset >= 0:
        lag = 0 if period <= dt * (1 + 1e-9) else 1  # see SlipTrial.peak_index
        dn = arr["dN"][max(k_pull0, min(onset - 1 + lag, len(arr["t"]) - 1))]
        contact = (dn > 0) & (dn >= params.contact_fraction * dn.max(axis=1, keepdims=True))
    return SlipTrial(
        grasp_force=float(grasp_force), block_mu=float(block_mu), gel_mu=float(gel.mu),
        mu_combined=mu_c, block_size=np.array([depth, width, height]), contact_area=area,
        delta0_predicted=predicted_delta0(gel, mu_c, area), pull_speed=v_pull, onset_speed=v_onset,
        t_pull=t_pull, time_step=dt, sensor_period=period, t=arr["t"], dN=arr["dN"], dS=arr["dS"],
        slip=slip, rel_speed=arr["vel"], pad_shear=arr["shear"],
        pull_target=v_pull * np.maximum(arr["t"] - t_pull, 0.0), normal_force=arr["Fn"],
        friction_force=arr["Ft"], markers_rest=rest, onset_index=int(onset), contact=contact,
        wall_time=time.perf_counter() - wall0)
