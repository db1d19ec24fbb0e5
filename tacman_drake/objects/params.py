"""The articulated objects' kinds and parameters: :class:`ObjectParams` (loaded by
``yaml_load_typed`` as a scenario's ``object``), :class:`BasePushParams`, the kind tables
(joint type, names, success threshold) and the hinge line.

Pure Python (no Drake). The SDFormat they describe is :mod:`.articulated`'s, the kinematic
model :mod:`.kinematics`'; the frames and conventions are those of :mod:`.articulated`.
"""

import math
from dataclasses import dataclass, field, replace
from typing import Optional

from tacman_drake.objects.handle import HandleParams  # noqa: F401  (re-exported)
from tacman_drake.objects.playboard import PlayboardParams
from tacman_drake.validation import check_nonnegative, check_positive, check_real

__all__ = [
    "BASE_MOUNTS",
    "BasePushParams",
    "FRONT_KINDS",
    "OBJECT_KINDS",
    "HandleParams",
    "ObjectParams",
    "hinge_line",
    "joint_name",
    "joint_type",
    "moving_link_name",
    "progress_unit",
    "success_threshold",
]


#: The four kinds of the paper's Fig. 7 (ambiguous priors): identical fronts and handle,
#: different articulation.
FRONT_KINDS = ("drawer", "cabinet_left", "cabinet_right", "cabinet_bottom")
#: Every supported object kind: the fronts, the imperfect-prior doors of Fig. 8 (``microwave``:
#: hinged on its left edge with the handle near the free edge; ``off_axis_door``: hinge set in
#: from the edge), the unknown-prior mechanisms of Fig. 9 (``ice_machine``: a lid that slides out
#: and tilts at once, a prismatic and a revolute joint coupled by a ``drake:mimic`` constraint;
#: ``vise``: a crank on a ``ScrewJoint``) and the Bézier ``playboard`` (Appendix C,
#: :mod:`tacman_drake.objects.playboard`).
OBJECT_KINDS = FRONT_KINDS + ("microwave", "off_axis_door", "ice_machine", "vise", "playboard")

# Revolute kinds: the hinge line in the moving link frame (origin at the
# centre of the front's outer face, axes parallel to world at q = 0) is
#   point = (0, sy * front_width / 2, sz * front_height / 2),  axis = axis.
# The axis sign is chosen so that positive q swings the free edge towards the
# robot (−x). Check for cabinet_left: the free edge relative to the hinge is
# r = (0, −w, 0); rotating by +q about −z gives (−w sin q, −w cos q, 0), whose
# x component is negative, i.e. towards the robot. Likewise right: r=(0, w, 0)
# about +z -> (−w sin q, w cos q, 0); bottom: r = (0, 0, h) about −y ->
# (−h sin q, 0, h cos q).
# A new hinged kind only needs a new entry here (and in OBJECT_KINDS).
_HINGES = {
    #               (sy, sz, axis)
    "cabinet_left": (+1.0, 0.0, (0.0, 0.0, -1.0)),
    "cabinet_right": (-1.0, 0.0, (0.0, 0.0, +1.0)),
    "cabinet_bottom": (0.0, -1.0, (0.0, -1.0, 0.0)),
    "microwave": (+1.0, 0.0, (0.0, 0.0, -1.0)),
    "off_axis_door": (+1.0, 0.0, (0.0, 0.0, -1.0)),
}
# Kind defaults of ObjectParams.hinge_inset [m]: the hinge line's distance in from the edge.
_DEFAULT_HINGE_INSET = {"off_axis_door": 0.10}
# Success thresholds beyond the paper's 0.25 m / 60° (Fig. 9 objects): the lid's slide [m] and
# the vise crank's turn [rad].
_ICE_MACHINE_TARGET = 0.10
_VISE_TARGET = math.radians(90.0)


# Purely cosmetic dimensions of the visual-only geometry [m].
CARCASS_WALL = 0.012  # thickness of the carcass walls
DRAWER_WALL = 0.008  # thickness of the drawer box walls
DRAWER_GAP = 0.004  # clearance between drawer box and carcass walls


#: Values of ObjectParams.base_mount.
BASE_MOUNTS = ("welded", "sliding")



@dataclass
class BasePushParams:
    """An external push on the carcass of a ``sliding`` object: the environment, not a method.

    The station applies ``force`` (world frame, constant in direction) at ``point`` (fixed on the
    carcass) from ``start_time`` for ``duration``; the magnitude ramps linearly up over the first
    ``ramp_time`` and down over the last (a trapezoid, impulse force·(duration − ramp_time)).

    Attributes:
        force: [fx, fy, fz] in world [N].
        point: application point in the carcass frame (origin at the front's outer-face centre,
            axes parallel to world at rest; the carcass spans x in [front_thickness,
            front_thickness + carcass_depth], y in ±front_width/2, z in ±front_height/2) [m].
        start_time: when the push begins [s].
        duration: how long it lasts [s]; 0 = no push.
        ramp_time: rise and fall time, <= duration / 2 [s].
    """

    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """[fx, fy, fz] in world, N."""
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Application point in the carcass frame, m (see the class docstring)."""
    start_time: float = 8.0
    """When the push begins, s."""
    duration: float = 0.0
    """How long it lasts, s; 0 = no push."""
    ramp_time: float = 0.05
    """Rise and fall time, ≤ duration / 2, s."""

    def validate(self, prefix: str = "base_push.") -> None:
        for name in ("force", "point"):
            v = getattr(self, name)
            if not isinstance(v, (list, tuple)) or len(v) != 3:
                raise ValueError(f"{prefix}{name} must be a 3-vector, got {v!r}")
            for k, x in enumerate(v):
                check_real(f"{prefix}{name}[{k}]", x)
        for name in ("start_time", "duration", "ramp_time"):
            check_nonnegative(prefix + name, getattr(self, name))
        if self.duration > 0 and self.ramp_time > self.duration / 2:
            raise ValueError(f"{prefix}ramp_time ({self.ramp_time}) must be <= duration / 2 "
                             f"({self.duration / 2})")

    @property
    def active(self) -> bool:
        return self.duration > 0 and any(x != 0 for x in self.force)

    def magnitude_scale(self, t: float) -> float:
        """The trapezoid's value in [0, 1] at time t [s]."""
        t0, T, r = self.start_time, self.duration, self.ramp_time
        if not (T > 0 and t0 <= t < t0 + T):
            return 0.0
        u = min(t - t0, t0 + T - t)
        return 1.0 if r <= 0 else min(1.0, u / r)


@dataclass
class ObjectParams:
    """Parameters of one articulated object (see module docstring).

    Coulomb joint friction is deliberately absent: Drake's SDF parser does
    not support ``<dynamics><friction>``.
    """

    kind: str = "drawer"
    """One of :data:`OBJECT_KINDS`."""
    front_width: float = 0.40
    """Front panel size along world y [m]."""
    front_height: float = 0.30
    """Front panel size along world z [m]."""
    front_thickness: float = 0.02
    """Front panel size along world x [m]; the panel occupies x in [x_front, x_front + front_thickness]
    when closed."""
    x_front: float = 0.75
    """World x of the front's outer face (towards the robot) [m]."""
    y_center: float = 0.0
    """World y of the front centre [m]."""
    z_center: float = 0.35
    """World z of the front centre [m]. The handle sits at the centre of the front."""
    carcass_depth: float = 0.40
    """Depth of the carcass behind the front, along +x [m]. Sets the visuals and the drawer's inertia
    envelope."""
    moving_mass: Optional[float] = None
    """Mass of the drawer/door link [kg]. ``None`` = kind default: 2.0 (drawer) or 1.5 (door). Resolved
    value: :attr:`resolved_moving_mass`. The handle adds 0.05 kg."""
    joint_damping: Optional[float] = None
    """Viscous damping of the joint, N·s/m (prismatic) or N·m·s/rad (revolute). ``None`` = kind default:
    2.0 (drawer) or 0.2 (door). Resolved value: :attr:`resolved_joint_damping`."""
    travel: float = 0.35
    """Prismatic upper limit [m] (drawer only)."""
    max_angle: float = 1.92
    """Revolute upper limit [rad] (doors only), in (0, pi]."""
    handle: HandleParams = field(default_factory=HandleParams)
    """The handle parameters."""
    hinge_inset: Optional[float] = None
    """Distance of the hinge line in from the front's edge, in the front plane [m] (doors). ``None`` =
    kind default: 0.10 for ``off_axis_door``, 0 otherwise (hinge on the edge)."""
    handle_offset: Optional[list[float]] = None
    """[dy, dz] position of the handle centre relative to the front centre, in the front plane [m].
    ``None`` = kind default: [0, 0]; ``microwave`` [−(front_width/2 − 0.07), 0] (near the free edge);
    ``ice_machine`` [0, −(front_height/2 − 0.05)] (near the lid's bottom edge); ``vise`` [0,
    crank_radius]."""
    slide_tilt_ratio: float = 6.0
    """``ice_machine`` only: the lid tilts by this many radians per metre of slide [rad/m] (a
    ``drake:mimic`` coupler)."""
    screw_pitch: float = 0.10
    """``vise`` only: the crank advances this far towards the robot per turn [m/rev] (``ScrewJoint``)."""
    crank_radius: float = 0.10
    """``vise`` only: distance of the crank's handle bar from the screw axis [m]; the default handle
    offset."""
    playboard: PlayboardParams = field(default_factory=PlayboardParams)
    """``playboard`` only: the board, groove and train
    (:class:`~tacman_drake.objects.playboard.PlayboardParams`). Its bar is ``handle``
    (``playboard.handle`` is replaced by it), so the station sizes the grasp from one place."""
    base_mount: str = "welded"
    """``"welded"`` (the carcass is welded to the world) or ``"sliding"`` (a free carcass on ball feet
    on a support, with Coulomb friction; see the module docstring). Not for ``playboard``."""
    base_mass: float = 20.0
    """``sliding`` only: mass of the carcass [kg] (a solid box over its envelope). The default 20 kg
    with ``base_mu`` 0.3 needs μ·m·g = 59 N to slide."""
    base_mu: float = 0.3
    """``sliding`` only: Coulomb friction of the feet on the support (static = dynamic) [-]."""
    base_push: BasePushParams = field(default_factory=BasePushParams)
    """``sliding`` only: an external push on the carcass (:class:`BasePushParams`; default: none)."""

    def __post_init__(self) -> None:
        self.validate()

    @property
    def is_prismatic(self) -> bool:
        """True when the primary joint translates (drawer, ice machine slide)."""
        return self.kind in ("drawer", "ice_machine")

    @property
    def resolved_moving_mass(self) -> float:
        """Mass of the moving link [kg], with the kind default applied."""
        if self.moving_mass is not None:
            return float(self.moving_mass)
        return {"drawer": 2.0, "ice_machine": 0.5, "vise": 0.5}.get(self.kind, 1.5)

    @property
    def resolved_joint_damping(self) -> float:
        """Joint damping (N·s/m or N·m·s/rad), kind default applied."""
        if self.joint_damping is not None:
            return float(self.joint_damping)
        return {"drawer": 2.0, "ice_machine": 2.0, "vise": 0.05}.get(self.kind, 0.2)

    @property
    def resolved_playboard(self) -> PlayboardParams:
        """``playboard`` with its bar set to ``handle``."""
        return replace(self.playboard, handle=self.handle)

    @property
    def resolved_hinge_inset(self) -> float:
        """Hinge line distance in from the front's edge [m], kind default applied."""
        if self.hinge_inset is not None:
            return float(self.hinge_inset)
        return _DEFAULT_HINGE_INSET.get(self.kind, 0.0)

    @property
    def resolved_handle_offset(self) -> tuple:
        """(dy, dz) of the handle centre from the front centre [m], kind default applied."""
        if self.handle_offset is not None:
            return float(self.handle_offset[0]), float(self.handle_offset[1])
        if self.kind == "microwave":
            return -(self.front_width / 2 - 0.07), 0.0
        if self.kind == "ice_machine":
            return 0.0, -(self.front_height / 2 - 0.05)
        if self.kind == "vise":
            return 0.0, float(self.crank_radius)
        return 0.0, 0.0

    @property
    def joint_upper_limit(self) -> float:
        """``travel`` [m] for the drawer and the ice machine's slide, ``max_angle`` [rad] for
        doors (the vise's screw has no limit in Drake: +inf)."""
        if self.kind == "vise":
            return math.inf
        return self.travel if self.is_prismatic else self.max_angle

    def validate(self) -> None:
        """Raises ValueError naming the offending field."""
        if self.kind not in OBJECT_KINDS:
            raise ValueError(
                f"kind must be one of {OBJECT_KINDS}, got {self.kind!r}")
        for name in ("front_width", "front_height", "front_thickness",
                     "carcass_depth", "travel", "max_angle"):
            check_positive(name, getattr(self, name))
        for name in ("x_front", "y_center", "z_center"):
            check_real(name, getattr(self, name))
        if self.moving_mass is not None:
            check_positive("moving_mass", self.moving_mass)
        if self.joint_damping is not None:
            check_nonnegative("joint_damping", self.joint_damping)
        if self.max_angle > math.pi:
            raise ValueError(
                f"max_angle must be <= pi rad, got {self.max_angle!r}")
        for name in ("slide_tilt_ratio", "screw_pitch", "crank_radius"):
            check_positive(name, getattr(self, name))
        if self.hinge_inset is not None:
            if self.kind not in _HINGES:
                raise ValueError(f"hinge_inset applies to hinged doors only, not {self.kind!r}")
            check_nonnegative("hinge_inset", self.hinge_inset)
            half = (self.front_height if self.kind == "cabinet_bottom" else self.front_width) / 2
            if self.hinge_inset >= half:
                raise ValueError(f"hinge_inset ({self.hinge_inset}) must be less than half the "
                                 f"front ({half}) so the hinge stays on the hinge side")
        if self.handle_offset is not None:
            if self.kind in ("vise", "playboard"):
                raise ValueError(f"handle_offset does not apply to {self.kind!r} (the vise's bar "
                                 "sits at crank_radius, the playboard's on its train)")
            if not isinstance(self.handle_offset, (list, tuple)) or len(self.handle_offset) != 2:
                raise ValueError(f"handle_offset must be [dy, dz], got {self.handle_offset!r}")
            for k, v in enumerate(self.handle_offset):
                check_real(f"handle_offset[{k}]", v)
        if self.carcass_depth <= 2 * CARCASS_WALL + DRAWER_GAP \
                + 2 * DRAWER_WALL:
            raise ValueError(
                f"carcass_depth ({self.carcass_depth}) too small for the "
                "carcass walls")
        if min(self.front_width, self.front_height) <= 2 * (
                CARCASS_WALL + DRAWER_GAP + DRAWER_WALL):
            raise ValueError(
                "front_width and front_height must exceed "
                f"{2 * (CARCASS_WALL + DRAWER_GAP + DRAWER_WALL)} m "
                "(carcass and drawer walls)")
        if not isinstance(self.handle, HandleParams):
            raise ValueError(
                f"handle must be a HandleParams, got {type(self.handle)}")
        self.handle.validate(prefix="handle.")
        if self.handle.length > self.front_width:
            raise ValueError(
                f"handle.length ({self.handle.length}) must not exceed "
                f"front_width ({self.front_width})")
        if self.base_mount not in BASE_MOUNTS:
            raise ValueError(f"base_mount must be one of {BASE_MOUNTS}, got {self.base_mount!r}")
        check_positive("base_mass", self.base_mass)
        check_nonnegative("base_mu", self.base_mu)
        if not isinstance(self.base_push, BasePushParams):
            raise ValueError(f"base_push must be a BasePushParams, got {type(self.base_push)}")
        self.base_push.validate()
        if self.base_mount == "sliding" and self.kind == "playboard":
            raise ValueError("base_mount 'sliding' is not available for the playboard")
        if self.base_push.active and self.base_mount != "sliding":
            raise ValueError("base_push needs base_mount: sliding (a welded carcass cannot move)")
        if self.kind == "playboard":
            if not isinstance(self.playboard, PlayboardParams):
                raise ValueError(f"playboard must be a PlayboardParams, got {type(self.playboard)}")
            if self.playboard.handle != HandleParams():
                raise ValueError("playboard.handle is replaced by object.handle: set the bar there")
            self.resolved_playboard.validate(prefix="playboard.")
            return  # no front panel
        along_y, along_z = ((self.handle.length, self.handle.height)
                            if self.handle.orientation == "horizontal"
                            else (self.handle.height, self.handle.length))
        dy, dz = self.resolved_handle_offset
        if self.kind == "vise":
            return  # the crank's bar is not on a front panel
        if abs(dy) + along_y / 2 > self.front_width / 2 + 1e-12:
            raise ValueError(
                f"handle.length/height and handle_offset put the bar beyond the front's width "
                f"({self.front_width})")
        if abs(dz) + along_z / 2 > self.front_height / 2 + 1e-12:
            raise ValueError(
                f"handle.length/height and handle_offset put the bar beyond the front's height "
                f"({self.front_height})")


def _validate_kind(kind: str) -> None:
    if kind not in OBJECT_KINDS:
        raise ValueError(f"kind must be one of {OBJECT_KINDS}, got {kind!r}")


def joint_type(kind: str) -> str:
    """What moves the handle: ``"prismatic"`` (drawer), ``"revolute"`` (doors, microwave),
    ``"prismatic+revolute"`` (ice machine: coupled slide and tilt), ``"screw"`` (vise) or
    ``"curve"`` (playboard: a train guided by a groove)."""
    _validate_kind(kind)
    if kind == "drawer":
        return "prismatic"
    if kind in _HINGES:
        return "revolute"
    return {"ice_machine": "prismatic+revolute", "vise": "screw", "playboard": "curve"}[kind]


def progress_unit(kind: str) -> str:
    """Unit of the object's progress measure (joint position or arc length): "m" or "rad"."""
    return "rad" if joint_type(kind) in ("revolute", "screw") else "m"


#: Primary joint of each kind: its position is the progress (the ice machine's tilt joint
#: follows its slide joint through a coupler; the playboard's train has a planar joint whose
#: progress is arc length, see tacman_drake.objects.playboard).
_JOINT_NAMES = {"drawer": "drawer_joint", "ice_machine": "lid_slide", "vise": "vise_screw",
                "playboard": "train_joint"}
_MOVING_LINKS = {"drawer": "drawer", "ice_machine": "lid", "vise": "crank", "playboard": "train"}


def joint_name(kind: str) -> str:
    """The primary joint: ``drawer_joint``, ``door_joint``, ``lid_slide``, ``vise_screw`` or
    ``train_joint``."""
    _validate_kind(kind)
    return _JOINT_NAMES.get(kind, "door_joint")


def moving_link_name(kind: str) -> str:
    """The link the handle is welded to: ``drawer``, ``door``, ``lid``, ``crank`` or ``train``."""
    _validate_kind(kind)
    return _MOVING_LINKS.get(kind, "door")


def success_threshold(kind: str) -> float:
    """Opening that counts as success, d_E of SR_W: 0.25 m (drawer), 60° (doors, as §V-A),
    0.10 m of slide (ice machine), 90° of crank (vise). Playboards: per board (arc length to
    the far end), see :func:`tacman_drake.objects.kinematics.ObjectKinematics.target`."""
    _validate_kind(kind)
    if kind == "drawer":
        return 0.25
    if kind in _HINGES:
        return math.radians(60.0)
    if kind == "ice_machine":
        return _ICE_MACHINE_TARGET
    if kind == "vise":
        return _VISE_TARGET
    raise ValueError("a playboard's target depends on its curve: use ObjectKinematics.target")

def hinge_line(p: ObjectParams) -> tuple:
    """(p_WO, a_W): a point on the hinge axis and its unit direction, in world at q = 0 (doors).

    The hinge lies in the front's outer-face plane, ``hinge_inset`` in from the hinge-side edge.
    """
    sy, sz, axis = _HINGES[p.kind]
    inset = p.resolved_hinge_inset
    origin = (0.0, sy * (p.front_width / 2 - inset), sz * (p.front_height / 2 - inset))
    return ((p.x_front, p.y_center + origin[1], p.z_center + origin[2]), axis)
