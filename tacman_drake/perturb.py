"""Perturbations a real robot meets, as scenario fields (``perturb:``) and ``--perturb K=V``.

Each perturbation is one physical knob with a unit, drawn reproducibly from the episode seed
(``run.seed``) and the scenario name, each from its own random stream (adding one perturbation
never changes another's draw). :func:`apply_perturbations` turns the requested ``perturb`` block
into the concrete fields of an ordinary scenario (a turned ``controller.direction_G``, a grasp
``offset_G``, sensor noise / dropout / latency / frame drops, a handle μ, a moving mass, a joint
damping, a :class:`HandlePushParams` push) and clears the block, so that the station, the
methods and the result record's ``scenario_hash`` all see one resolved world; the draws go into
the record (``perturbation``). :func:`resolve_scenario` is the one resolve step of an episode:
it validates a scenario and applies its perturbations once, and hands an already-resolved scenario
back as it is (no copy, no second validation), so ``run_episode``, ``build_episode_diagram`` and
``MakeTacManStation`` can each be given either.

Nothing here imports pydrake: the CLI parses ``--perturb`` without Drake.
"""


import copy
import dataclasses
import math
import weakref
import zlib
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from tacman_drake.frames import SENSOR_PROFILES

NUMERIC_FIELDS = ("direction_deg", "grasp_offset_mm", "noise_mm", "dropout", "latency_ms",
                  "frame_drop", "mu_scale", "mass_scale", "damping_scale", "push_n")
PERTURB_FIELDS = NUMERIC_FIELDS + ("sensor_profile",)


@dataclass
class PerturbParams:
    """Requested perturbations of one episode (all off by default).

    Every draw uses ``numpy.random.default_rng([run.seed, crc32(scenario name), stream])``.
    """

    direction_deg: float = 0.0
    """deg: the preliminary direction r (``controller.direction_G``) turned by this angle about
    a random axis ⟂ r (the paper's Fig. 15 misaligned direction). The pre-planned baseline's
    whole model path is turned by the same rotation about the initial grasp point
    (``run.prior_turn_G``)."""
    grasp_offset_mm: float = 0.0
    """mm: the initial grasp moved by this much in a random direction of the bar's plane
    (G's y–z plane: along the bar and across it, the approach depth), added to
    ``grasp.offset_G``."""
    noise_mm: float = 0.0
    """mm: standard deviation ζ of Gaussian noise on every marker coordinate (combined with
    ``sensor.noise_std`` as a root sum of squares). The paper's simulation uses ζ = 0.05 mm."""
    dropout: float = 0.0
    """Fraction in [0, 1) of the markers a tracker loses in each frame (reported NaN), combined
    with ``sensor.dropout`` as independent losses."""
    latency_ms: float = 0.0
    """ms: every frame (markers, pressure, X_GS) arrives this much later after its exposure
    (added to ``sensor.latency``). Unannounced: no method is told; each frame's stamp carries its
    capture time, from which the methods read its age."""
    frame_drop: float = 0.0
    """Probability in [0, 1) that a frame never arrives, combined with ``sensor.frame_drop`` as
    independent losses (the ports keep the previous frame and its stamp)."""
    mu_scale: float = 1.0
    """Factor on the gel–handle contact's friction coefficient (Drake's combined
    2μ_gμ_h/(μ_g + μ_h)), realised by setting the handle's μ_h; must stay below 2μ_g/μ_c."""
    mass_scale: float = 1.0
    """Factor on the moving part's mass (drawer/door front, playboard train)."""
    damping_scale: float = 1.0
    """Factor on the object's joint damping (N·s/m or N·m·s/rad; playboards: both)."""
    push_n: float = 0.0
    """N: a push of this magnitude on the handle body, in a random world direction, for
    ``push_duration`` s, starting when the object has moved a random fraction in
    ``push_window`` of its success target (mid-task for every method, however fast)."""
    sensor_profile: str = ""
    """A named sensor (``gelsight_mini``, ``digit``; :data:`tacman_drake.frames.SENSOR_PROFILES`)
    instead of the ideal one, laid over the ``sensor`` fields as ``sensor.profile`` is ("" :
    none); the robust suite's camera rows."""
    push_duration: float = 0.2
    """s: how long the push lasts."""
    push_window: list[float] = field(default_factory=lambda: [0.25, 0.75])
    """[lo, hi], fractions of the target: the push starts when the ground-truth progress first
    reaches a fraction drawn uniformly in it."""

    def validate(self) -> None:
        """Raises ValueError naming the offending ``perturb.`` field."""
        if self.sensor_profile and self.sensor_profile not in SENSOR_PROFILES:
            raise ValueError(f"perturb.sensor_profile must be one of {', '.join(SENSOR_PROFILES)} or empty, "
                             f"got {self.sensor_profile!r}")
        for name in NUMERIC_FIELDS + ("push_duration",):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"perturb.{name} must be a finite number, got {v!r}")
        for name in ("direction_deg", "grasp_offset_mm", "noise_mm", "latency_ms", "push_n"):
            if getattr(self, name) < 0:
                raise ValueError(f"perturb.{name} must be >= 0, got {getattr(self, name)}")
        if not 0 <= self.direction_deg < 90:
            raise ValueError(f"perturb.direction_deg must be in [0, 90) deg, got {self.direction_deg}")
        for name in ("dropout", "frame_drop"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"perturb.{name} must be in [0, 1), got {getattr(self, name)}")
        for name in ("mu_scale", "mass_scale", "damping_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"perturb.{name} must be > 0, got {getattr(self, name)}")
        if not self.push_duration > 0:
            raise ValueError(f"perturb.push_duration must be > 0 s, got {self.push_duration}")
        w = self.push_window
        if len(w) != 2 or not (0 <= w[0] <= w[1] <= 1):
            raise ValueError(f"perturb.push_window must be [lo, hi] with 0 <= lo <= hi <= 1, got {w!r}")

    @property
    def active(self) -> bool:
        return self.requested() != {}

    def requested(self) -> dict:
        """The perturbations that differ from 'off', by name (for the record)."""
        off = PerturbParams()
        return {k: getattr(self, k) for k in PERTURB_FIELDS if getattr(self, k) != getattr(off, k)}


@dataclass
class HandlePushParams:
    """A push on the handle body: the environment, not a method (see :class:`PerturbParams`).

    The station applies ``force_W`` (N, world frame, at the handle frame's origin) for
    ``duration`` s from the first time the object's progress reaches ``start_fraction`` of its
    success target. Zero force: no push.
    """

    force_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """The push, N, world frame, at the handle frame's origin."""
    start_fraction: float = 0.5
    """Progress (share of the success target) at which it starts, in [0, 1]."""
    duration: float = 0.2
    """How long it lasts, s."""

    @property
    def active(self) -> bool:
        return self.duration > 0 and any(x != 0 for x in self.force_W)

    def validate(self) -> None:
        if len(self.force_W) != 3 or not all(math.isfinite(x) for x in self.force_W):
            raise ValueError(f"handle_push.force_W must be a finite 3-vector (N), got {self.force_W!r}")
        if not 0 <= self.start_fraction <= 1:
            raise ValueError(f"handle_push.start_fraction must be in [0, 1], got {self.start_fraction}")
        if not self.duration >= 0:
            raise ValueError(f"handle_push.duration must be >= 0 s, got {self.duration}")


# Stream tags: one independent stream per perturbation.
_STREAMS = {name: k + 1 for k, name in enumerate(PERTURB_FIELDS)}


def _rng(scenario, name: str) -> np.random.Generator:
    return np.random.default_rng([int(scenario.run.seed), zlib.crc32(scenario.name.encode()), _STREAMS[name]])


def _unit_perpendicular(r: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A unit vector ⟂ r, uniform on the circle."""
    a = np.array([1.0, 0.0, 0.0]) if abs(r[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(r, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(r, e1)
    phi = rng.uniform(0.0, 2 * math.pi)
    return math.cos(phi) * e1 + math.sin(phi) * e2


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: the 3×3 rotation by ``angle`` (rad) about the unit ``axis``."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def handle_mu_for_contact_scale(mu_gel: float, mu_handle: float, scale: float) -> float:
    """The handle μ_h' giving the contact the combined coefficient scale·2μ_gμ_h/(μ_g + μ_h)."""
    c = scale * 2 * mu_gel * mu_handle / (mu_gel + mu_handle)
    if not c < 2 * mu_gel:
        raise ValueError(f"perturb.mu_scale={scale}: a combined μ of {c:.3g} needs a handle μ above any "
                         f"finite value with the gel's μ = {mu_gel} (the combination saturates at 2μ_g)")
    return c * mu_gel / (2 * mu_gel - c)


def _either(p: float, q: float) -> float:
    """The probability of either of two independent losses (drops, repeats, lost markers)."""
    return float(1 - (1 - p) * (1 - q))


def _apply_profile(sensor, prof) -> None:
    """Lays a named :class:`~tacman_drake.frames.SensorProfile` over ``sensor``'s fields (in place)
    and marks the sensor resolved (``profile: ideal``)."""
    sensor.period = float(prof.period)
    sensor.latency = float(sensor.latency + prof.latency)
    sensor.latency_jitter = float(math.hypot(sensor.latency_jitter, prof.latency_jitter))
    sensor.noise_std = float(math.hypot(sensor.noise_std, prof.noise_std))
    sensor.frame_drop = _either(sensor.frame_drop, prof.frame_drop)
    sensor.frame_repeat = _either(sensor.frame_repeat, prof.frame_repeat)
    sensor.dropout = _either(sensor.dropout, prof.dropout)
    sensor.profile = "ideal"


def apply_perturbations(scenario):
    """(resolved scenario, draws): the scenario with ``perturb`` realised in concrete fields and
    cleared, and the drawn values (JSON-ready; ``{}`` when nothing is perturbed). The input is
    not modified; a resolved scenario resolves to itself."""
    p = scenario.perturb
    p.validate()
    profile = getattr(scenario.sensor, "profile", "ideal")
    if not p.active and profile == "ideal":
        return scenario, {}
    s = copy.deepcopy(scenario)
    draws: dict = {"requested": p.requested()} if p.active else {}
    if profile != "ideal" and p.sensor_profile not in ("", "ideal"):
        raise ValueError(f"sensor.profile={profile} and perturb.sensor_profile={p.sensor_profile}: "
                         "one sensor at a time")
    if p.sensor_profile not in ("", "ideal"):
        profile = p.sensor_profile
    if profile != "ideal":
        _apply_profile(s.sensor, SENSOR_PROFILES[profile])
        draws["sensor_profile"] = profile
    if p.direction_deg > 0:
        r = np.asarray(s.controller.direction_G, dtype=float)
        r = r / np.linalg.norm(r)
        axis = _unit_perpendicular(r, _rng(scenario, "direction_deg"))
        R = rotation_about(axis, math.radians(p.direction_deg))
        s.controller.direction_G = [float(x) for x in R @ r]
        turn = Rotation.from_matrix(R) * Rotation.from_rotvec(s.run.prior_turn_G)
        s.run.prior_turn_G = [float(x) for x in turn.as_rotvec()]  # the pre-planned model, turned alike
        draws["direction_axis_G"] = [round(float(x), 6) for x in axis]
        draws["direction_G"] = [round(float(x), 6) for x in s.controller.direction_G]
    if p.grasp_offset_mm > 0:
        phi = _rng(scenario, "grasp_offset_mm").uniform(0.0, 2 * math.pi)
        d_G = 1e-3 * p.grasp_offset_mm * np.array([0.0, math.cos(phi), math.sin(phi)])
        s.grasp.offset_G = [float(a + b) for a, b in zip(s.grasp.offset_G, d_G)]
        draws["grasp_offset_G_mm"] = [round(1e3 * float(x), 4) for x in d_G]
    if p.noise_mm > 0:
        s.sensor.noise_std = float(math.hypot(s.sensor.noise_std, 1e-3 * p.noise_mm))
    if p.dropout > 0:
        s.sensor.dropout = _either(s.sensor.dropout, p.dropout)
    if p.latency_ms > 0:  # unannounced: the frames' stamps are all any method learns of it
        s.sensor.latency = float(s.sensor.latency + 1e-3 * p.latency_ms)
    if p.frame_drop > 0:
        s.sensor.frame_drop = _either(s.sensor.frame_drop, p.frame_drop)
    if p.mu_scale != 1.0:
        s.object.handle.mu = float(handle_mu_for_contact_scale(s.gel.mu, s.object.handle.mu, p.mu_scale))
        draws["handle_mu"] = round(s.object.handle.mu, 6)
    if p.mass_scale != 1.0:
        if s.object.kind == "playboard":
            s.object.playboard.train_mass = float(p.mass_scale * s.object.playboard.train_mass)
        else:
            s.object.moving_mass = float(p.mass_scale * s.object.resolved_moving_mass)
    if p.damping_scale != 1.0:
        if s.object.kind == "playboard":
            pb = s.object.playboard
            pb.translational_damping = float(p.damping_scale * pb.translational_damping)
            pb.rotational_damping = float(p.damping_scale * pb.rotational_damping)
        else:
            s.object.joint_damping = float(p.damping_scale * s.object.resolved_joint_damping)
    if p.push_n > 0:
        rng = _rng(scenario, "push_n")
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        frac = float(rng.uniform(*p.push_window))
        s.handle_push = HandlePushParams(force_W=[float(p.push_n * x) for x in u], start_fraction=frac,
                                         duration=float(p.push_duration))
        draws["push_force_W"] = [round(float(x), 4) for x in s.handle_push.force_W]
        draws["push_start_fraction"] = round(frac, 4)
    s.perturb = PerturbParams()
    return s, draws


_RESOLVED: "weakref.WeakValueDictionary" = weakref.WeakValueDictionary()
"""id → the scenario objects :func:`resolve_scenario` returned (weakly held: a scenario leaves
when it is garbage collected). A copy (``copy.deepcopy``, ``dataclasses.replace``, a pickle sent to
a worker) is a new object and not in it."""


def is_resolved(scenario) -> bool:
    """True if ``scenario`` is an object :func:`resolve_scenario` returned and its ``perturb``
    block and ``sensor.profile`` are still resolved (cleared, ``ideal``)."""
    return (_RESOLVED.get(id(scenario)) is scenario and not scenario.perturb.active
            and getattr(scenario.sensor, "profile", "ideal") == "ideal")


def resolve_scenario(scenario):
    """(resolved scenario, draws): ``scenario`` validated (``Scenario.validate()``), its
    ``perturb`` block and ``sensor.profile`` realised in concrete fields by
    :func:`apply_perturbations` (the result validated too when anything was applied), and the
    drawn values (JSON-ready; ``{}`` when nothing is perturbed).

    The fast path: a scenario this function returned (:func:`is_resolved`) comes back as it is,
    with ``{}`` — no copy, no validation, no draw — so passing a resolved scenario down
    (``run_episode`` → ``build_episode_diagram`` → ``MakeTacManStation``) resolves it once. A
    resolved scenario changed in place is taken as it is unless its ``perturb`` block or
    ``sensor.profile`` is set again; a copy of one (``dataclasses.replace``, ``copy.deepcopy``) is
    validated again (its perturbations are not drawn again: they are cleared). The input is not
    modified. Raises ValueError naming the offending field.
    """
    if is_resolved(scenario):
        return scenario, {}
    scenario.validate()
    resolved, draws = apply_perturbations(scenario)
    if resolved is not scenario:
        resolved.validate()
    _RESOLVED[id(resolved)] = resolved
    return resolved, draws


def parse_perturb(text: str) -> dict:
    """``"direction_deg=20,noise_mm=0.05"`` → ``{"direction_deg": 20.0, "noise_mm": 0.05}``
    (``sensor_profile`` takes a profile's name);
    ValueError naming a bad item (unknown key, not a number, given twice, out of its range)."""
    out: dict = {}
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            raise ValueError(f"--perturb {text!r}: empty item (expected K=V[,K=V...])")
        if "=" not in item:
            raise ValueError(f"--perturb {item!r}: expected K=V, e.g. direction_deg=20")
        key, value = (x.strip() for x in item.split("=", 1))
        if key not in PERTURB_FIELDS:
            raise ValueError(f"--perturb: unknown perturbation {key!r}; "
                             f"choose from {', '.join(PERTURB_FIELDS)}")
        if key in out:
            raise ValueError(f"--perturb: {key!r} given twice")
        if key == "sensor_profile":
            if value not in SENSOR_PROFILES:
                raise ValueError(f"--perturb sensor_profile: expected one of {', '.join(SENSOR_PROFILES)}, "
                                 f"got {value!r}")
            out[key] = value
            continue
        try:
            out[key] = float(value)
        except ValueError:
            raise ValueError(f"--perturb {key}: expected a number, got {value!r}") from None
    try:  # each value in its range, as the scenario's perturb block will check it
        PerturbParams(**out).validate()
    except ValueError as e:
        raise ValueError(f"--perturb {text}: {e}") from None
    return out


def with_perturbations(scenario, values: dict):
    """A copy of ``scenario`` whose ``perturb`` block has ``values`` set (then validated)."""
    s = copy.deepcopy(scenario)
    s.perturb = dataclasses.replace(s.perturb, **values)
    s.perturb.validate()
    return s
