"""Scenarios: everything a run needs, as typed dataclasses loaded with ``yaml_load_typed``.

A scenario is one YAML document whose keys mirror :class:`Scenario`. Every omitted field takes
its default (the paper's values, Table I; each field's docstring gives its unit); an unknown or
ill-typed field is an error that names it. Built-in scenarios live in
``tacman_drake/scenarios/*.yaml``. This module is the schema only (the dataclasses, their checks
and YAML dump; it imports no station and no library); loading any scenario — built-in, library
object, path, YAML text, dotted overlays — is :func:`tacman_drake.catalog.load_scenario`::

    from tacman_drake.catalog import load_scenario
    scenario = load_scenario("drawer")                                # built-in
    scenario = load_scenario("prismatic_7")                           # library object
    scenario = load_scenario("my_scene.yaml", overlays=["gel.mu=0.6"])  # any path, a field set
"""


import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.multibody.plant import MultibodyPlantConfig

from tacman_drake.gripper import GelParams, GripperParams
from tacman_drake.marker_filter import MarkerFilterParams, StaticAverageParams
from tacman_drake.objects import ObjectParams
from tacman_drake.params import ServoParams, TacManParams
from tacman_drake.perturb import HandlePushParams, PerturbParams

SCENARIO_DIR = Path(__file__).parent / "scenarios"


def _default_plant_config() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(
        time_step=0.003,  # s; SAP with implicit PD shear joints: stable, ΔN within 1 % of 2 ms, RTF ≥ 1
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        contact_surface_representation="polygon",
    )


@dataclass
class ArmParams:
    """The 7-DoF arm and its Cartesian command path."""

    base_xyz: list[float] = field(default_factory=lambda: [-0.2, 0.15, 0.0])
    """World position of the arm's base_link, m. With the default objects (front at x = 0.75 m)
    this keeps the whole drawer stroke (0.35 m) and a door swing to ≈ 70° inside the arm's
    joint limits."""
    base_yaw: float = 0.3
    """Rotation of the base about world z, rad."""
    q_nominal: list[float] = field(
        default_factory=lambda: [0.0, 0.6, math.pi, -1.9, 0.0, -0.9, math.pi / 2])
    """Seed and centering posture for IK, rad (elbow up, wrist forward)."""
    diff_ik_period: float = 0.01
    """Differential IK integration period, s (100 Hz Cartesian command, as on the Gen3's
    high-level API; the joint PD loop itself is the plant's implicit PD at every step)."""
    command_interpolation: str = "hold"
    """How the joints' PD reference [q_d, v_d] spans a ``diff_ik_period``. ``hold`` (default, what
    every committed record used): each update's integrated positions q_k+1 = q_k + v·period are held
    for the period, so the stiff PD sees q_d jump ahead by v·period every update and v_d = v
    between — a staircase reference the arm follows with a jerk each period (at 0.12 m/s the pads'
    shear joints ring by ≈ ±0.1 mm, docs/limits.md). ``linear``: a first-order hold, q_d(t) = q_k +
    v·(t − t_k) from the period's start t_k, reaching q_k+1 at the next update, v_d = v — the
    reference a joint controller interpolating its setpoints between high-level commands follows."""
    joint_velocity_limit: float = 0.87
    """Joint speed limit used by differential IK, rad/s (Gen3 actuator spec)."""
    joint_centering_gain: float = 0.05
    """Null-space pull towards q_nominal in differential IK, 1/s."""
    control: str = "position"
    """How the arm follows ``X_WG_command``: ``position`` (differential IK → the joints' stiff
    implicit PD, gains in tacman_drake/models/gen3/gen3.sdf, + gravity feed-forward) or ``impedance``
    (torque control, the joint PD gains removed: τ = J_Gᵀ·F + g(q) + null-space posture torque, with
    F = K·e − D·V_WG the Cartesian impedance wrench at the grasp frame G about the commanded
    pose; see tacman_drake.impedance). The ``impedance_*`` fields apply only to ``impedance``."""
    impedance_translational_stiffness: float = 800.0
    """K_t, N/m, isotropic. A soft-to-medium Cartesian spring for a 7-DoF arm of this class
    (torque-controlled arms run ≈ 200–3000 N/m): 1 cm of deflection per 8 N, so a 25 N grip
    friction limit is reached ≈ 3 cm off the equilibrium."""
    impedance_rotational_stiffness: float = 30.0
    """K_r, N·m/rad, isotropic about G. 1° of twist per 0.52 N·m. The torque is explicit in the
    3 ms plant step: the stiffest mode (roll about the approach axis, ≈ 1.0e-3 kg·m² effective
    inertia) has ω·h ≈ 0.52, inside the one-mode bound ω·h < 0.83 at ζ = 1; the linearised loop
    at the start pose goes unstable above K_r ≈ 96 (K_t ≈ 3.2e4, ζ ≈ 2.1). The station rejects
    gains whose linearised loop is unstable."""
    impedance_damping_ratio: float = 1.0
    """ζ, dimensionless. The 6×6 Cartesian damping is D(q) = 2ζ·Λ^½-weighted √K (double
    diagonalisation on the operational-space inertia Λ(q)): every Cartesian mode gets ratio ζ
    (D ≈ 2ζ√(K·m) per mode, N·s/m and N·m·s/rad). Isotropic scalar dampers cannot: Λ's
    rotational part spans 1.0e-3 to 0.17 kg·m², so one scalar is either unstable (explicit) on
    the roll or ≈ 10× underdamped on the other axes."""
    impedance_nullspace_stiffness: float = 2.0
    """K_n, N·m/rad: joint-space pull towards the start configuration (the IK solution of the
    initial grasp), projected into the dynamically consistent null space of J_G so it never
    moves G. It only keeps the redundant elbow from drifting."""
    impedance_nullspace_damping: float = 1.0
    """D_n, N·m·s/rad: joint-space damping of the self-motion, projected like K_n. Explicit too,
    so its bound depends on the self-motion's inertia: ≈ 11 at the drawer's start pose at 3 ms,
    but below 1 where the self-motion is mostly the wrist; the station then halves it until the
    sampled loop is stable (``StationInfo.impedance_nullspace_damping``; the result record's
    ``impedance_nullspace_damping_used`` when lowered)."""

    def validate(self) -> None:
        """Raises ValueError naming the offending ``arm.`` field."""
        if self.control not in ("position", "impedance"):
            raise ValueError(f"arm.control must be position or impedance, got {self.control!r}")
        if self.command_interpolation not in ("hold", "linear"):
            raise ValueError("arm.command_interpolation must be hold or linear, got "
                             f"{self.command_interpolation!r}")
        for name in ("diff_ik_period", "joint_velocity_limit", "impedance_translational_stiffness",
                     "impedance_rotational_stiffness", "impedance_damping_ratio"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"arm.{name} must be a positive number, got {value!r}")
        for name in ("impedance_nullspace_stiffness", "impedance_nullspace_damping"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"arm.{name} must be a number >= 0, got {value!r}")


SENSOR_FAULTS = ("", "stale", "lost", "nan", "inf")


@dataclass
class SensorFaultParams:
    """A failing sensor: from ``start_time`` (s) on, pad ``side`` (left | right) stops publishing
    (``stale``: its last frame is repeated for ever), loses every marker (``lost``: all NaN),
    or reports corrupt values (``nan`` / ``inf`` in every marker coordinate). ``kind: ""``: none."""

    kind: str = ""
    """``stale``, ``lost``, ``nan``, ``inf``, or ``""`` for none."""
    side: str = "left"
    """The failing pad: ``left`` or ``right``."""
    start_time: float = 1.0
    """When the fault begins, s."""

    def validate(self) -> None:
        if self.kind not in SENSOR_FAULTS:
            raise ValueError(f"sensor.fault.kind must be one of {', '.join(map(repr, SENSOR_FAULTS))}, "
                             f"got {self.kind!r}")
        if self.side not in ("left", "right"):
            raise ValueError(f"sensor.fault.side must be left or right, got {self.side!r}")
        if not (math.isfinite(self.start_time) and self.start_time >= 0):
            raise ValueError(f"sensor.fault.start_time must be >= 0 s, got {self.start_time}")


@dataclass
class SensorParams:
    """GelSightSensor timing and noise: a named ``profile`` and the fields it is laid over."""

    profile: str = "ideal"
    """A named sensor (:data:`tacman_drake.frames.SENSOR_PROFILES`): ``ideal`` (the default: a
    fresh, noise-free frame every 10 ms, no delay), ``gelsight_mini`` (25 Hz, ≈ 40 ms old,
    ≈ 17.5 Hz delivered, noisy) or ``digit`` (60 Hz). A profile other than ``ideal`` is laid over
    the fields below as perturbations are (its period replaces ``period``, which must then be
    left at its default; latency adds; jitter and noise add as root sums of squares; drops,
    repeats and dropout as independent losses); the resolved scenario shows the result."""
    period: float = 0.01
    """Camera frame period, s (100 Hz)."""
    noise_std: float = 0.0
    """Standard deviation ζ of the Gaussian noise on every marker coordinate, m."""
    dropout: float = 0.0
    """Fraction of the markers reported missing (NaN) in each frame, drawn anew per frame, in
    [0, 1): a tracker that loses markers. The tactile methods leave them out and carry on."""
    latency: float = 0.0
    """Mean exposure-to-arrival delay of every frame (markers, pressure, X_GS, stamp), s. The
    frame carries its capture time; no method is told this number."""
    latency_jitter: float = 0.0
    """Standard deviation of the delay, s (truncated at ±4σ): a frame that draws a long delay can
    arrive after the next one (late, with an older stamp)."""
    frame_drop: float = 0.0
    """Probability in [0, 1) that a frame never arrives (its sequence number is skipped)."""
    frame_repeat: float = 0.0
    """Probability in [0, 1) that the driver delivers the previous frame again in a frame's place
    (old stamp and sequence number)."""
    arrival_resolution: float = 0.005
    """How finely arrival times between captures are resolved, s (the sensor's update period is
    the frame period divided into whole parts no longer than this)."""
    seed: int = 0
    """Seed of the sensor's own random draws (noise, dropout, dropped and repeated frames, arrival
    jitter), ≥ 0; ``--seed`` sets it with the episode's."""
    fault: SensorFaultParams = field(default_factory=SensorFaultParams)
    """An injected sensor fault (none by default), for fault tests and studies."""


@dataclass
class PreprocessParams:
    """The tactile pre-processing step (:class:`tacman_drake.preprocess.TactilePreprocessor`)
    between the sensors and the tactile methods: off by default."""

    enabled: bool = False
    """Insert the pre-processing step between the sensors and the method."""
    period: float = 0.005
    """Update period, s: a filtered frame appears up to this long after the raw one (its stamp
    keeps the capture time)."""
    temporal_filter: bool = True
    """Run each pad's frames through the per-marker Kalman filter (``filter``); false: frames pass
    to the spatial step unchanged."""
    filter: MarkerFilterParams = field(default_factory=MarkerFilterParams)
    """The per-marker Kalman filter (units and trade-offs in :mod:`tacman_drake.marker_filter`)."""
    static_average: StaticAverageParams = field(default_factory=StaticAverageParams)
    """Averaging of each pad's frames while its contact stands still, after the temporal filter
    (:class:`tacman_drake.marker_filter.StaticAverager`); ``static_average.window`` 0: off."""
    shear_smoothing: int = 0
    """Grid radius, in marker spacings, of the spatial mean applied to each marker's tangential
    displacement ΔS after the temporal filter (:func:`tacman_drake.marker_filter.smooth_shear`:
    1 = the 3 × 3 neighbourhood; ΔN is never smoothed); 0: off."""

    def validate(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"preprocess.period must be > 0 s, got {self.period}")
        v = self.shear_smoothing
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"preprocess.shear_smoothing must be an integer >= 0, got {v!r}")
        self.filter.validate()
        self.static_average.validate()


@dataclass
class GraspParams:
    """How the gripper starts and squeezes."""

    force: float = 16.0
    """Squeezing force of each pad on the handle, N: ΔN ≈ 0.95 mm ≈ e_n/2 on the default bar, as
    the paper grasps. (18 N gave 1.07 mm, close enough to α·e_n = 1.2 mm that the slow rise of ΔN
    during a long door opening tripped the normal bound for good at 37°.)"""
    ramp_time: float = 0.2
    """Time to ramp the grasp force from 0, s."""
    clearance: float = 0.0015
    """Initial gap between each pad face and the handle, m."""
    settle_time: float = 0.4
    """Time after the ramp before the grasp counts as settled, s."""
    offset_G: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Offset of the grasp point from the handle centre, in the gripper frame G, m."""


@dataclass
class RunParams:
    simulation_time: float = 60.0
    """Cap on simulated time, s (the door opens 60° in ≈ 30 s)."""
    pull_speed: float = 0.04
    """Speed of the baselines, m/s: the pre-planned handle along its path (at the start), the
    impedance equilibrium along the preliminary direction."""
    seed: int = 0
    """Episode seed (the perturbations' draws), ≥ 0."""
    prior_xi_std: float = 0.0
    """Standard deviation σ of the noise ξ ~ N(0, σ²) on the pre-planned baseline's model, in
    the model's units (revolute radius m, prismatic direction rad, Bézier control points m;
    see tacman_drake.priors). The paper's §V-B uses variance 0.01, i.e. σ = 0.1."""
    prior_radius_scale: float = 1.0
    """Factor on the pre-planned baseline's revolute radius (Fig. 8's imperfect prior: 1.1)."""
    prior_turn_G: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """The pre-planned baseline's whole model path turned about the initial grasp point by this
    rotation, a rotation vector in the grasp frame G, rad (``perturb.direction_deg`` sets it to the
    turn it gives r, so the model is misaligned as the tactile methods' direction is)."""


@dataclass
class Scenario:
    """One episode's world: plant settings, robot, gel, object, sensor and run parameters."""

    name: str = "drawer"
    """The scenario's name, as records and logs show it."""
    plant_config: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    """Drake's MultibodyPlantConfig: discrete SAP at ``time_step`` (3 ms), hydroelastic contact
    with fallback, polygon contact surfaces."""
    arm: ArmParams = field(default_factory=ArmParams)
    """The 7-DoF arm: where it stands, its start and nominal joints, its PD and differential IK."""
    gripper: GripperParams = field(default_factory=GripperParams)
    """The parallel gripper and its two gel pads (``gripper.gel``)."""
    object: ObjectParams = field(default_factory=ObjectParams)
    """The articulated object: its kind, joint, handle and where it stands."""
    sensor: SensorParams = field(default_factory=SensorParams)
    """The tactile sensors' frames: rate, latency, noise, dropped and repeated frames, a fault."""
    grasp: GraspParams = field(default_factory=GraspParams)
    """The grasp: squeeze force per pad, its ramp and the settling time."""
    run: RunParams = field(default_factory=RunParams)
    """The episode: time cap, the baselines' speed and prior, the seed."""
    controller: TacManParams = field(default_factory=TacManParams)
    """The paper's method (``tacman``), and the §III bounds every tactile method answers to."""
    servo: ServoParams = field(default_factory=ServoParams)
    """The continuous tactile servo's gains and limits (``servo``)."""
    perturb: PerturbParams = field(default_factory=PerturbParams)
    """Requested perturbations (rough direction, grasp offset, sensor noise / dropout / latency /
    frame drops, friction, mass, damping, a push), drawn from the episode seed; see
    :mod:`tacman_drake.perturb`. Resolved into the fields above by ``apply_perturbations``."""
    handle_push: HandlePushParams = field(default_factory=HandlePushParams)
    """A push on the handle body (the environment's), by default none; ``perturb.push_n`` sets it."""
    preprocess: PreprocessParams = field(default_factory=PreprocessParams)
    """The tactile pre-processing step between the sensors' ports and the methods (off)."""

    @property
    def gel(self) -> GelParams:
        return self.gripper.gel

    # Pickling (a spawn pool's job, a Ray task): pydrake's MultibodyPlantConfig does not pickle,
    # so it travels as its fields and is rebuilt on the other side. copy.deepcopy takes this path too.
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        cfg = state["plant_config"]
        state["plant_config"] = {f.name: getattr(cfg, f.name) for f in type(cfg).__fields__}
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        if isinstance(state.get("plant_config"), dict):
            state["plant_config"] = MultibodyPlantConfig(**state["plant_config"])
        self.__dict__.update(state)

    def validate(self) -> None:
        cfg = self.plant_config
        if not (math.isfinite(cfg.time_step) and cfg.time_step > 0):
            raise ValueError("plant_config.time_step must be a finite number > 0 (a discrete plant is "
                             f"required), got {cfg.time_step}")
        if cfg.discrete_contact_approximation not in ("sap", "similar", "lagged"):
            raise ValueError("plant_config.discrete_contact_approximation must be sap, similar or "
                             f"lagged (PD shear joints and the finger coupler need SAP), got "
                             f"{cfg.discrete_contact_approximation!r}")
        self.gripper.validate()
        self.arm.validate()
        if self.arm.control == "position" and not cfg.time_step <= self.arm.diff_ik_period + 1e-12:
            raise ValueError(f"plant_config.time_step must be <= arm.diff_ik_period "
                             f"({self.arm.diff_ik_period} s: differential IK commands the arm at least "
                             f"once a plant step), got {cfg.time_step}")
        try:
            self.object.validate()
        except ValueError as e:
            raise ValueError(f"object.{e}") from None
        if len(self.arm.base_xyz) != 3:
            raise ValueError("arm.base_xyz must have 3 entries")
        if len(self.arm.q_nominal) != 7:
            raise ValueError("arm.q_nominal must have 7 entries")
        if len(self.grasp.offset_G) != 3:
            raise ValueError("grasp.offset_G must have 3 entries")
        if not self.sensor.period > 0:
            raise ValueError("sensor.period must be > 0")
        if not self.sensor.noise_std >= 0:  # also rejects NaN
            raise ValueError("sensor.noise_std must be >= 0")
        if not 0 <= self.sensor.dropout < 1:
            raise ValueError(f"sensor.dropout must be in [0, 1), got {self.sensor.dropout}")
        if not 0 <= self.sensor.frame_drop < 1:
            raise ValueError(f"sensor.frame_drop must be in [0, 1), got {self.sensor.frame_drop}")
        if not (math.isfinite(self.sensor.latency) and self.sensor.latency >= 0):
            raise ValueError(f"sensor.latency must be >= 0 s, got {self.sensor.latency}")
        if not (math.isfinite(self.sensor.latency_jitter) and self.sensor.latency_jitter >= 0):
            raise ValueError(f"sensor.latency_jitter must be >= 0 s, got {self.sensor.latency_jitter}")
        if not 0 <= self.sensor.frame_repeat < 1:
            raise ValueError(f"sensor.frame_repeat must be in [0, 1), got {self.sensor.frame_repeat}")
        if not (math.isfinite(self.sensor.arrival_resolution) and self.sensor.arrival_resolution > 0):
            raise ValueError(f"sensor.arrival_resolution must be > 0 s, got {self.sensor.arrival_resolution}")
        from tacman_drake.frames import SENSOR_PROFILES

        if self.sensor.profile not in SENSOR_PROFILES:
            raise ValueError(f"sensor.profile must be one of {', '.join(SENSOR_PROFILES)}, "
                             f"got {self.sensor.profile!r}")
        if self.sensor.profile != "ideal" and self.sensor.period != SensorParams.period:
            raise ValueError(f"sensor.period={self.sensor.period} with sensor.profile={self.sensor.profile}: "
                             f"the profile sets the period; leave sensor.period at its default "
                             f"({SensorParams.period}) or use profile ideal")
        self.sensor.fault.validate()
        self.preprocess.validate()
        self.perturb.validate()
        self.handle_push.validate()
        if self.sensor.seed < 0:
            raise ValueError("sensor.seed must be >= 0")
        if self.run.seed < 0:
            raise ValueError("run.seed must be >= 0")
        if not (math.isfinite(self.run.pull_speed) and self.run.pull_speed > 0):
            raise ValueError(f"run.pull_speed must be > 0 m/s, got {self.run.pull_speed}")
        if not self.run.prior_xi_std >= 0:
            raise ValueError("run.prior_xi_std must be >= 0")
        if not self.run.prior_radius_scale > 0:
            raise ValueError("run.prior_radius_scale must be > 0")
        if len(self.run.prior_turn_G) != 3 or not all(math.isfinite(x) for x in self.run.prior_turn_G):
            raise ValueError("run.prior_turn_G must be a finite 3-vector (rad), "
                             f"got {self.run.prior_turn_G!r}")
        if not 0 < self.grasp.force <= self.gripper.max_force:
            raise ValueError(f"grasp.force must be in (0, gripper.max_force={self.gripper.max_force}] N")
        for name in ("ramp_time", "settle_time", "clearance"):
            if not getattr(self.grasp, name) >= 0:
                raise ValueError(f"grasp.{name} must be >= 0")
        self.controller.validate()
        self.servo.validate()
        if not self.run.simulation_time > 0:
            raise ValueError("run.simulation_time must be > 0")


class ScenarioError(ValueError):
    """A scenario file or name that cannot be loaded; the message names the file and field."""


def builtin_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def schema_fields(schema) -> dict:
    if dataclasses.is_dataclass(schema):
        import typing

        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema)}
    fields = getattr(schema, "__fields__", None)  # pydrake config structs
    if fields:
        return {f.name: f.type for f in fields}
    return {}


def _raise():
    raise ValueError


def check_tree(data, schema, path: str) -> None:
    """Names the dotted path of the first unknown field or ill-typed scalar in ``data``."""
    import typing

    origin = typing.get_origin(schema)
    if origin is typing.Union:
        args = [a for a in typing.get_args(schema) if a is not type(None)]
        if data is None:
            return
        schema = args[0]
        origin = typing.get_origin(schema)
    if origin is list:
        if not isinstance(data, list):
            raise ScenarioError(f"{path}: expected a list, got {data!r}")
        (item,) = typing.get_args(schema) or (None,)
        for k, x in enumerate(data):
            if item is not None:
                check_tree(x, item, f"{path}[{k}]")
        return
    fields = schema_fields(schema)
    if fields:
        if not isinstance(data, dict):
            raise ScenarioError(f"{path or 'scenario'}: expected a mapping, got {data!r}")
        for key, value in data.items():
            if key not in fields:
                where = f"{path}.{key}" if path else key
                raise ScenarioError(f"unknown field {where!r} (known: {', '.join(fields)})")
            check_tree(value, fields[key], f"{path}.{key}" if path else key)
        return
    if schema is float and (isinstance(data, bool) or not isinstance(data, (int, float))):
        # PyYAML (YAML 1.1) reads 3.0e5 as a string; Drake's loader takes it as a number.
        try:
            float(data) if isinstance(data, str) and data.strip().lower() not in ("nan", "inf", "-inf") \
                else _raise()
        except (TypeError, ValueError):
            raise ScenarioError(f"{path}: expected a number, got {data!r}") from None
    if schema is int and (isinstance(data, bool) or not isinstance(data, int)):
        raise ScenarioError(f"{path}: expected an integer, got {data!r}")
    if schema is str and not isinstance(data, str):
        raise ScenarioError(f"{path}: expected a string, got {data!r}")
    if schema is bool and not isinstance(data, bool):
        raise ScenarioError(f"{path}: expected true/false, got {data!r}")


def scenario_to_yaml(scenario: Scenario) -> str:
    """The scenario as YAML (``yaml_dump_typed``), every field written; ``load_scenario(data=...)``
    reads it back equal."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(scenario)


def scenario_to_dict(scenario: Scenario) -> dict:
    """Plain-dict view (for logs and JSON); Drake config structs become their fields."""

    def conv(obj):
        if dataclasses.is_dataclass(obj):
            return {f.name: conv(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        if isinstance(obj, MultibodyPlantConfig):
            return {k: getattr(obj, k) for k in dir(obj) if not k.startswith("_")
                    and not callable(getattr(obj, k))}
        if isinstance(obj, (list, tuple)):
            return [conv(x) for x in obj]
        return obj

    return conv(scenario)


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 (first 16 hex digits) of the fully resolved scenario: every field, defaults included."""
    text = json.dumps(scenario_to_dict(scenario), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
