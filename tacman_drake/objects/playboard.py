"""The Bézier playboard of the Tac-Man paper (§V-A, Appendix "Generate Random 1-DoF Playboards").

A horizontal board lies on the table. A groove follows a random Bézier curve B(u), u ∈ [0, 1];
a toy train carries two cylindrical locating pins (radius r_pin) that ride in the groove, and a
straight handle bar stands up from the train, grasped top-down. Physics does the constraining:

* the train is on a **planar joint** (x, y, yaw in the board plane — the paper's "distance joint
  keeping the train in the board plane"); gravity is normal to the board, so the joint carries the
  weight and the train never touches the board face;
* **only contact between the pins and the groove walls** keeps it on the curve. The walls are a
  chain of thin rigid boxes along both sides of the curve plus an end wall at each end; pins and
  walls have no hydroelastic properties, so under ``hydroelastic_with_fallback`` they make point
  contact. Nothing is scripted.

Three modules, each usable on its own:

1. :mod:`.curves` — pure geometry (numpy/scipy, no Drake): :class:`BezierCurve`,
   :class:`GroovePath` (the curve extended by straight lines past both ends, by arc length),
   :func:`sample_control_points` and the train's placement along the groove.
2. this module — :class:`PlayboardParams` (``yaml_load_typed``-loadable) and
   :func:`make_playboard_sdf`.
3. :mod:`.playboard_model` — :class:`Playboard`, the kinematic model an evaluator and the
   pre-planned baseline use (``train_positions(s)``, ``progress(q)``, ``target``, ``X_WH(s)``,
   ``with_control_points``).

World and board frames
----------------------
World W: z up, the robot's arm base at the origin looking along +x. The curve lives in an
``area_H × area_W`` rectangle (H along world x, W along world y) centred at ``center_xyz``,
which lies on the board's top surface: the default area spans x ∈ [0.15, 0.55] m,
y ∈ [−0.30, 0.30] m at z = 0.05 m. Curve points are world (x, y); the curve's plane is the
board top z = center_xyz[2].

Board frame B (link ``board``, welded to world): origin at ``center_xyz``, axes parallel to W.
Its top surface is z_B = 0. The groove walls occupy z_B ∈ [−wall_height, 0] (rails standing on a
base plate whose top is the groove floor z_B = −wall_height). There is no collision floor.

Arc length s
------------
All positions along the groove are arc lengths [m] along B measured from B(0); the groove
centre line is extended by straight lines along the end tangents (s < 0 before B(0), s > L past
B(1), L = curve length), see :class:`GroovePath`.

Train frame T and the planar joint
----------------------------------
Link ``train``; frame T: origin at the train's *reference point* — the midpoint of the two pin
centres, at board-top height (z_B = 0); x_T from the rear pin to the front pin (forward along
the curve), z_T up. Pin centres are at (±pin_spacing/2, 0) in T.

When both pins are on the groove centre line, the reference point is off the curve by the
sagitta of the pin chord (≤ pin_spacing² / (8 R), R the local radius of curvature: ≤ 5.7 mm at
the default 35 mm minimum radius, 0 on straight parts). *The train's arc-length position* s is
defined as the arc length of the projection of the reference point onto the centre line; for
a circular bend this projection is the arc's midpoint between the pins and x_T is exactly the
curve tangent there.

Planar joint ``train_joint`` (``<drake:joint type="planar">``): parent frame F = ``train_start``
(attached to the link ``plane_anchor``, welded to the board), child frame = T. Its three
positions (x, y, θ) are p_FT = (x, y, 0), R_FT = Rz(θ). F is the train's pose at the start,
so the **SDF's default positions (0, 0, 0) are the start**: reference point projected onto
B(η), both pins on the centre line. Use :meth:`Playboard.train_positions` for other s.
(``plane_anchor`` exists because Drake filters collisions between a joint's parent and child
bodies: were the joint attached to ``board``, the pin–wall contacts would be filtered.)

Handle frame H (link ``handle``, frame ``handle_frame``), the convention shared with the other
objects: H x = grasp approach direction, into the object = world −z (down into the board);
H y = the bar's long axis = x_T (forward along the curve); H z = H x × H y = −y_T, the
horizontal direction across the groove along which the fingers pinch. The bar is a
rigid-hydroelastic box (depth along H x, length along H y, height along H z) centred on H,
``handle.standoff`` above the train body's top face; H is at p_TH = (0, 0, train_gap +
train_height + standoff). Two visual-only posts join the bar to the train.

Success: the train has travelled ``target`` = d_E along the groove from its start, i.e. its
front pin reached B(1) (exactly: the reference point's projection reached the arc length it has
when the front pin centre is at B(1)). The end wall lets the front pin travel ``end_overtravel``
past B(1), so the target is physically reachable.
"""

import math
from dataclasses import dataclass, field, fields

import numpy as np

from tacman_drake.objects.curves import BezierCurve, GroovePath, TrainTable, sample_control_points
from tacman_drake.objects.handle import HandleParams, handle_link_body
from tacman_drake.objects.sdf_text import fmt as _f, inertial_box as _inertial, vec as _vec
from tacman_drake.validation import check_int, check_nonnegative, check_positive, check_real

__all__ = ["PLAYBOARD_MODEL_NAME", "TRAIN_JOINT_NAME", "PlayboardParams", "make_playboard_sdf"]

PLAYBOARD_MODEL_NAME = "playboard"
TRAIN_JOINT_NAME = "train_joint"


# =============================================================================================
# 2. Parameters.
# =============================================================================================


@dataclass
class PlayboardParams:
    """Parameters of one playboard. Defaults: the paper's Table A1 where it gives a value.
    """

    order: int = 3
    """Bézier order n = n_ctrl − 1, 2 … 5 (paper: n_ctrl = 3 … 6)."""
    seed: int = 0
    """Sampling seed (≥ 0); the control points are a function of (order, seed)."""
    control_points: list[float] = field(default_factory=list)
    """Explicit control points, flattened [x0, y0, x1, y1, …] [m], relative to the area centre (world
    axes). Empty (default) = sample them from (order, seed). If given, there must be order + 1
    points, and they are used as is (no rejection)."""
    area_H: float = 0.40
    """Area size along world x, H [m] (paper 40 cm)."""
    area_W: float = 0.60
    """Area size along world y, W [m] (paper 60 cm)."""
    padding: float = 0.04
    """w [m] (paper 4 cm): far-apart parts of the curve stay ≥ w apart (see
    :meth:`BezierCurve.self_intersects`), and the board is (H + 2w) × (W + 2w)."""
    min_radius_of_curvature: float = 0.035
    """Smallest admissible radius of curvature of a sampled curve [m]; must be ≥ 2·pin_radius +
    groove_clearance/2 (see :func:`sample_control_points`)."""
    eta: float = 0.02
    """The train starts at B(η) (paper η = 0.02) [-], in (0, 0.5)."""
    center_xyz: list[float] = field(default_factory=lambda: [0.35, 0.0, 0.05])
    """World position of the area centre on the board's top surface [m]. Default (0.35, 0, 0.05): with
    the arm base at the origin looking along +x the area spans x ∈ [0.15, 0.55], y ∈ [−0.3, 0.3]."""
    pin_radius: float = 0.015
    """r_pin, radius of the two locating pins [m] (paper 1.5 cm)."""
    groove_clearance: float = 0.003
    """c [m]; the groove is 2·r_pin + c wide, so a centred pin has c/2 of play on each side."""
    wall_height: float = 0.015
    """Groove depth = height of the wall boxes [m]."""
    wall_thickness: float = 0.005
    """Thickness of each wall box [m]. Must be ≤ padding − groove width so the walls of two legs
    ``padding`` apart never reach into each other's groove."""
    board_thickness: float = 0.02
    """Base plate thickness (visual only) [m]."""
    end_overtravel: float = 0.01
    """How far the front pin centre can travel past B(1) before the end wall stops it, and the rear pin
    behind its start position [m]."""
    pin_spacing: float = 0.04
    """Distance between the two pin centres [m] (> 2·pin_radius)."""
    train_height: float = 0.025
    """Height of the train body [m]; its bottom face is ``train_gap`` above the board top."""
    train_gap: float = 0.002
    """Clearance between the train body and the board top [m]."""
    train_mass: float = 0.3
    """Mass of the train link (body + pins) [kg]; the handle link adds 0.05 kg."""
    translational_damping: float = 2.0
    """Viscous damping of the planar joint's x and y [N·s/m]."""
    rotational_damping: float = 0.02
    """Viscous damping of the planar joint's yaw [N·m·s/rad]."""
    pin_wall_mu: float = 0.1
    """Coulomb friction of pins and walls, static = dynamic [-] (low: greased groove). Point contact;
    both sides get the same properties (these): Drake's combination 2·μ1·μ2/(μ1 + μ2) gives this
    value for the pair."""
    contact_stiffness: float = 2.0e5
    """``drake:point_contact_stiffness`` of each pin and wall [N/m]; Drake combines the pair in series
    (k/2)."""
    contact_dissipation: float = 10.0
    """``drake:hunt_crossley_dissipation`` [s/m] (TAMSI / similar / lagged)."""
    contact_relaxation_time: float = 0.002
    """``drake:relaxation_time`` [s] (SAP; the pair's values add)."""
    handle: HandleParams = field(default_factory=HandleParams)
    """The bar (:class:`~tacman_drake.objects.handle.HandleParams`). Here ``length`` lies along the
    curve tangent (H y), ``depth`` is vertical (H x, world −z), ``height`` is across the groove (H
    z), and ``standoff`` is the height of the bar centre above the train's top face."""

    def __post_init__(self) -> None:
        self.validate()

    @property
    def groove_width(self) -> float:
        """2·pin_radius + groove_clearance [m]."""
        return 2.0 * self.pin_radius + self.groove_clearance

    @property
    def groove_half_width(self) -> float:
        """Distance from the centre line to each wall face [m]."""
        return 0.5 * self.groove_width

    def validate(self, prefix: str = "") -> None:
        """Raises ValueError naming the offending field (``prefix`` + name)."""
        P = prefix
        check_int(P + "order", self.order, 2, 5)
        check_int(P + "seed", self.seed, 0)
        for name in ("area_H", "area_W", "padding", "min_radius_of_curvature", "pin_radius",
                     "groove_clearance", "wall_height", "wall_thickness", "board_thickness",
                     "pin_spacing", "train_height", "train_gap", "train_mass",
                     "contact_stiffness"):
            check_positive(P + name, getattr(self, name))
        for name in ("end_overtravel", "translational_damping", "rotational_damping",
                     "pin_wall_mu", "contact_dissipation", "contact_relaxation_time"):
            check_nonnegative(P + name, getattr(self, name))
        if not 0.0 < check_real(P + "eta", self.eta) < 0.5:
            raise ValueError(f"{P}eta must be in (0, 0.5), got {self.eta!r}")
        if len(self.center_xyz) != 3:
            raise ValueError(f"{P}center_xyz must have 3 entries, got {list(self.center_xyz)!r}")
        for i, v in enumerate(self.center_xyz):
            check_real(f"{P}center_xyz[{i}]", v)
        cp = list(self.control_points)
        if cp:
            for i, v in enumerate(cp):
                check_real(f"{P}control_points[{i}]", v)
            if len(cp) != 2 * (self.order + 1):
                raise ValueError(
                    f"{P}control_points must hold order + 1 = {self.order + 1} (x, y) points "
                    f"({2 * (self.order + 1)} numbers), got {len(cp)} numbers")
        if self.pin_spacing <= 2.0 * self.pin_radius:
            raise ValueError(f"{P}pin_spacing ({self.pin_spacing}) must exceed 2·pin_radius "
                             f"({2 * self.pin_radius}) so the pins are distinct")
        r_lim = 2.0 * self.pin_radius + 0.5 * self.groove_clearance
        if self.min_radius_of_curvature < r_lim:
            raise ValueError(
                f"{P}min_radius_of_curvature ({self.min_radius_of_curvature}) must be >= "
                f"2·pin_radius + groove_clearance/2 = {r_lim} m so the pins can turn")
        if self.wall_thickness > self.padding - self.groove_width:
            raise ValueError(
                f"{P}wall_thickness ({self.wall_thickness}) must be <= padding − groove width "
                f"= {self.padding - self.groove_width:.4g} m")
        if not isinstance(self.handle, HandleParams):
            raise ValueError(f"{P}handle must be a HandleParams, got {type(self.handle)}")
        self.handle.validate(prefix=P + "handle.")

    def control_points_area(self) -> np.ndarray:
        """(order + 1, 2) control points relative to the area centre [m] (sampled if not given)."""
        if self.control_points:
            return np.asarray(self.control_points, float).reshape(-1, 2)
        return sample_control_points(
            self.order, self.seed, H=self.area_H, W=self.area_W, padding=self.padding,
            min_radius=self.min_radius_of_curvature, end_extension=self.max_run_out())

    def max_run_out(self) -> float:
        """Upper bound [m] on the straight groove run-out past either curve end (used in the
        self-intersection check): half the pin spacing + pin radius + overtravel + wall."""
        return (0.5 * self.pin_spacing + self.pin_radius + self.end_overtravel
                + self.wall_thickness)


# =============================================================================================
# 4. SDFormat.
# =============================================================================================




def _visual(name: str, pose: str, geometry: str, color: str, ind: str) -> str:
    return (f"{ind}<visual name=\"{name}\"><pose>{pose}</pose>"
            f"<geometry>{geometry}</geometry>"
            f"<material><diffuse>{color}</diffuse></material></visual>\n")


def _box(size) -> str:
    return f"<box><size>{_vec(*size)}</size></box>"


def _point_contact_props(p: PlayboardParams, ind: str) -> str:
    return (
        f"{ind}  <drake:proximity_properties>\n"
        f"{ind}    <drake:mu_dynamic>{_f(p.pin_wall_mu)}</drake:mu_dynamic>\n"
        f"{ind}    <drake:mu_static>{_f(p.pin_wall_mu)}</drake:mu_static>\n"
        f"{ind}    <drake:point_contact_stiffness>{_f(p.contact_stiffness)}"
        f"</drake:point_contact_stiffness>\n"
        f"{ind}    <drake:hunt_crossley_dissipation>{_f(p.contact_dissipation)}"
        f"</drake:hunt_crossley_dissipation>\n"
        f"{ind}    <drake:relaxation_time>{_f(p.contact_relaxation_time)}"
        f"</drake:relaxation_time>\n"
        f"{ind}  </drake:proximity_properties>\n")


_WALL_SAGITTA = 2.0e-4  # [m] max deviation of a wall box face (chord) from the offset curve
_WALL_SEG_MAX = 0.02  # [m] max wall box length along the centre line
_WALL_SEG_MIN = 1.0e-3  # [m] min wall box length (only reached on curves too tight anyway)
_COLOR_BOARD = "0.92 0.92 0.90 1"
_COLOR_WALL = "0.60 0.60 0.62 1"
_COLOR_TRAIN = "0.80 0.12 0.10 1"
_COLOR_PIN = "0.20 0.20 0.22 1"
# R_TH: columns H x = −z_T, H y = x_T, H z = −y_T; as roll-pitch-yaw (SDF <pose> convention
# R = Rz(yaw) Ry(pitch) Rx(roll)): (0, π/2, −π/2).
_RPY_TH = (0.0, 0.5 * math.pi, -0.5 * math.pi)


def _wall_vertices(path: GroovePath, h: float) -> np.ndarray:
    """Arc lengths of the wall-chain vertices from s_min to s_max.

    Step Δ = min(_WALL_SEG_MAX, R·sqrt(8·tol/(R + h))) with R the smallest radius of curvature
    over the next _WALL_SEG_MAX: the box faces are chords of the offset curves at distance h,
    and on the outside of a bend (radius R + h, chord ≈ Δ(R + h)/R) the chord's sagitta is
    Δ²(R + h)/(8R²) ≤ tol = _WALL_SAGITTA. Inside a bend the chord is recessed (the groove
    locally widens by ≤ tol).
    """
    s_tab, _, _, k_tab = path.table()
    k_abs = np.abs(k_tab)
    verts = [path.s_min]
    s = path.s_min
    while s < path.s_max - 1e-9:
        i0 = int(np.searchsorted(s_tab, s))
        i1 = int(np.searchsorted(s_tab, s + _WALL_SEG_MAX)) + 1
        k_max = float(np.max(k_abs[max(i0 - 1, 0):i1])) if i1 > i0 else 0.0
        if k_max > 1e-9:
            R = 1.0 / k_max
            step = R * math.sqrt(8.0 * _WALL_SAGITTA / (R + h))
            step = min(max(step, _WALL_SEG_MIN), _WALL_SEG_MAX)
        else:
            step = _WALL_SEG_MAX
        s = min(s + step, path.s_max)
        if path.s_max - s < 0.25 * _WALL_SEG_MIN:
            s = path.s_max
        verts.append(s)
    return np.asarray(verts)


def _groove_boxes(p: PlayboardParams, path: GroovePath, center_xy: np.ndarray):
    """Wall boxes in the board frame: list of (name, (x, y, yaw), (lx, ly, lz))."""
    h, t, hz = p.groove_half_width, p.wall_thickness, p.wall_height
    sv = _wall_vertices(path, h)
    c = path.point(sv) - center_xy
    n = path.normal(sv)
    boxes = []
    overlap = 1e-4  # [m] each box is this much longer at both ends: no seams in the face
    for side, sigma in (("left", 1.0), ("right", -1.0)):
        q = c + sigma * h * n
        for k in range(len(sv) - 1):
            e = q[k + 1] - q[k]
            ell = float(np.linalg.norm(e))
            if ell < 1e-9:
                continue
            eh = e / ell
            m = sigma * np.array([-eh[1], eh[0]])  # away from the groove
            ctr = 0.5 * (q[k] + q[k + 1]) + 0.5 * t * m
            yaw = math.atan2(eh[1], eh[0])
            boxes.append((f"wall_{side}_{k:04d}", (ctr[0], ctr[1], yaw),
                          (ell + 2 * overlap, t, hz)))
    for name, s_end, sign in (("end_start", path.s_min, -1.0), ("end_far", path.s_max, 1.0)):
        pe = path.point(s_end) - center_xy
        te = path.tangent(s_end)
        ctr = pe + sign * 0.5 * t * te
        boxes.append((f"wall_{name}", (ctr[0], ctr[1], math.atan2(te[1], te[0])),
                      (t, 2 * h + 2 * t, hz)))
    return boxes


def _board_link(p: PlayboardParams, geo: "PlayboardGeometry", include_groove: bool) -> str:
    ind = "      "
    hz = p.wall_height
    boxes = _groove_boxes(p, geo.path, geo.center_xy) if include_groove else []
    # Base plate: the paper's (H + 2w) × (W + 2w), grown if a run-out pokes past it.
    x_lo, x_hi = -0.5 * p.area_H - p.padding, 0.5 * p.area_H + p.padding
    y_lo, y_hi = -0.5 * p.area_W - p.padding, 0.5 * p.area_W + p.padding
    for _, (x, y, yaw), (lx, ly, _) in boxes:
        r = 0.5 * math.hypot(lx, ly) + 0.005
        x_lo, x_hi = min(x_lo, x - r), max(x_hi, x + r)
        y_lo, y_hi = min(y_lo, y - r), max(y_hi, y + r)
    plate = (x_hi - x_lo, y_hi - y_lo, p.board_thickness)
    plate_c = (0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi), -hz - 0.5 * p.board_thickness)
    out = [
        "    <link name=\"board\">\n",
        ("      <!-- Frame B: origin at center_xyz on the board's top surface, axes parallel "
         "to world.\n"
         "           Base plate top = groove floor z = -wall_height (visual only); the groove "
         "walls\n"
         f"           ({len(boxes)} boxes, z in [-wall_height, 0]) are the only collision "
         "geometry. -->\n"),
        f"      <pose>{_vec(*geo.center_xyz)} 0 0 0</pose>\n",
        _inertial(1.0, plate_c, plate, "Welded to world: nominal inertia.", ind),
        _visual("plate", f"{_vec(*plate_c)} 0 0 0", _box(plate), _COLOR_BOARD, ind),
    ]
    props = _point_contact_props(p, ind)
    for name, (x, y, yaw), size in boxes:
        pose = f"{_vec(x, y, -0.5 * hz)} 0 0 {_f(yaw)}"
        out.append(_visual(name, pose, _box(size), _COLOR_WALL, ind))
        out.append(f"{ind}<collision name=\"{name}\"><pose>{pose}</pose>"
                   f"<geometry>{_box(size)}</geometry>\n{props}{ind}</collision>\n")
    out.append("    </link>\n")
    return "".join(out)


def _train_link(p: PlayboardParams) -> str:
    ind = "      "
    body = (p.pin_spacing + 2 * p.pin_radius + 0.01, p.groove_width + 0.01, p.train_height)
    body_c = (0.0, 0.0, p.train_gap + 0.5 * p.train_height)
    # Visual pins: from just above the groove floor to the train body's bottom.
    z_bot = -p.wall_height + 0.001
    z_top = p.train_gap
    pin_len = z_top - z_bot
    pin_zc = 0.5 * (z_top + z_bot)
    # Collision pins: cylinders (axis z_T) inside the wall's height band, 1 mm short of its top
    # and bottom, so the only possible contact is a pin's side against a wall's face or edge.
    col_len = p.wall_height - 0.002
    col_zc = -0.5 * p.wall_height
    props = _point_contact_props(p, ind)
    out = [
        "    <link name=\"train\">\n",
        ("      <!-- Frame T: origin = midpoint of the pin centres at board-top height, x "
         "forward\n"
         "           (rear pin -> front pin), z up. Only the pins collide. -->\n"),
        "      <pose relative_to=\"train_start\">0 0 0 0 0 0</pose>\n",
        _inertial(p.train_mass, body_c, body, "Train body (pins' mass included).", ind),
        _visual("body", f"{_vec(*body_c)} 0 0 0", _box(body), _COLOR_TRAIN, ind),
    ]
    for name, x in (("pin_rear", -0.5 * p.pin_spacing), ("pin_front", 0.5 * p.pin_spacing)):
        out.append(_visual(name, f"{_vec(x, 0, pin_zc)} 0 0 0",
                           f"<cylinder><radius>{_f(p.pin_radius)}</radius>"
                           f"<length>{_f(pin_len)}</length></cylinder>", _COLOR_PIN, ind))
        out.append(
            f"{ind}<collision name=\"{name}\"><pose>{_vec(x, 0, col_zc)} 0 0 0</pose>"
            f"<geometry><cylinder><radius>{_f(p.pin_radius)}</radius>"
            f"<length>{_f(col_len)}</length></cylinder></geometry>\n{props}{ind}</collision>\n")
    out.append("    </link>\n")
    return "".join(out)


def _handle_link(p: PlayboardParams) -> str:
    """The bar (:func:`~tacman_drake.objects.handle.handle_link_body`) riding on the train."""
    z_h = p.train_gap + p.train_height + p.handle.standoff
    return (
        "    <link name=\"handle\">\n"
        "      <!-- Frame H = handle_frame: x down (approach, world -z), y along the bar = x_T\n"
        "           (forward along the curve), z = x X y = -y_T (pinch direction). -->\n"
        f"      <pose relative_to=\"train\">{_vec(0, 0, z_h)} "
        f"{' '.join(format(v, '.17g') for v in _RPY_TH)}</pose>\n"
        + handle_link_body(p.handle, "      ")
        + "    </link>\n")


class PlayboardGeometry:
    """Everything make_playboard_sdf and Playboard derive from the parameters."""

    def __init__(self, p: PlayboardParams):
        p.validate()
        self.params = p
        self.center_xyz = np.asarray(p.center_xyz, float)
        self.center_xy = self.center_xyz[:2]
        self.ctrl_W = p.control_points_area() + self.center_xy
        self.curve = BezierCurve(self.ctrl_W)
        L = self.curve.length
        if not L > 2.0 * p.pin_spacing:
            raise ValueError(f"control_points: the curve ({L:.4g} m long) must be longer than "
                             f"2·pin_spacing = {2 * p.pin_spacing} m")
        d = p.pin_spacing
        margin = d + p.pin_radius + p.end_overtravel + 0.02
        # Groove run-outs are set below; first tabulate generously past both ends.
        table_path = GroovePath(self.curve, 0.0, 0.0, table_margin=margin)
        self.train = TrainTable(table_path, d, -margin + 1e-6, L + margin - d - 1e-6)
        self.s_start = self.curve.arc_length(p.eta)
        _, _, a0, _ = self.train.at(self.s_start)
        b_end = L + p.end_overtravel  # the far end wall stops the front pin here
        ext_start = max(0.0, p.pin_radius + p.end_overtravel - a0)
        ext_end = p.end_overtravel + p.pin_radius
        self.path = GroovePath(self.curve, ext_start, ext_end, table_margin=margin)
        self.s_front_at_end = self.train.s_at_front(L)
        self.target = self.s_front_at_end - self.s_start
        self.s_stop = self.train.s_at_front(b_end)
        xy0, psi0, _, _ = self.train.at(self.s_start)
        self.F_in_B = (xy0 - self.center_xy, psi0)  # train_start frame F in B: ((x, y), yaw)


def make_playboard_sdf(params: PlayboardParams, include_groove: bool = True) -> str:
    """SDFormat 1.9 text of one model named ``playboard`` (see the module docstring).

    ``include_groove=False`` drops the wall boxes (kinematics-only or timing comparisons); every
    frame is unchanged.
    """
    if not isinstance(params, PlayboardParams):
        raise TypeError(f"expected PlayboardParams, got {type(params)}")
    return geometry_sdf(PlayboardGeometry(params), include_groove)


def geometry_sdf(geo: PlayboardGeometry, include_groove: bool) -> str:
    p = geo.params
    (fx, fy), fyaw = geo.F_in_B
    header_lines = [
        "Generated by tacman_drake.objects.playboard.make_playboard_sdf. Do not edit by hand.",
        "Parameters: " + ", ".join(f"{f.name}={getattr(p, f.name)!r}" for f in fields(p)
                                   if f.name not in ("handle", "control_points")),
        "Control points (world xy, m): " + "; ".join(_vec(*q) for q in geo.ctrl_W),
        "Handle: " + ", ".join(f"{f.name}={getattr(p.handle, f.name)!r}"
                               for f in fields(p.handle)),
        (f"Curve length {geo.curve.length:.6f} m; start s = {geo.s_start:.6f} m; "
         f"target d_E = {geo.target:.6f} m."),
    ]
    header = "".join(f"  <!-- {line} -->\n" for line in header_lines)
    pd = p.translational_damping
    return (
        "<?xml version=\"1.0\"?>\n"
        "<sdf version=\"1.9\" xmlns:drake=\"http://drake.mit.edu\">\n"
        f"{header}"
        f"  <model name=\"{PLAYBOARD_MODEL_NAME}\">\n"
        f"{_board_link(p, geo, include_groove)}"
        "    <link name=\"plane_anchor\">\n"
        "      <!-- Carries the planar joint (Drake filters parent-child collisions, so the "
        "joint\n"
        "           must not attach to the board that holds the walls). No geometry. -->\n"
        "      <pose relative_to=\"board\">0 0 0 0 0 0</pose>\n"
        + _inertial(0.1, (0, 0, 0), (0.01, 0.01, 0.01), "Welded: nominal.", "      ") +
        "    </link>\n"
        "    <frame name=\"train_start\" attached_to=\"plane_anchor\">\n"
        "      <!-- Joint frame F: the train frame T at the start (reference point projected "
        "on B(eta)). -->\n"
        f"      <pose relative_to=\"board\">{_vec(fx, fy, 0)} 0 0 {_f(fyaw)}</pose>\n"
        "    </frame>\n"
        f"{_train_link(p)}"
        f"{_handle_link(p)}"
        "    <frame name=\"handle_frame\" attached_to=\"handle\">\n"
        "      <pose relative_to=\"handle\">0 0 0 0 0 0</pose>\n"
        "    </frame>\n"
        "    <joint name=\"board_weld\" type=\"fixed\">\n"
        "      <parent>world</parent>\n"
        "      <child>board</child>\n"
        "    </joint>\n"
        "    <joint name=\"plane_anchor_weld\" type=\"fixed\">\n"
        "      <parent>board</parent>\n"
        "      <child>plane_anchor</child>\n"
        "    </joint>\n"
        f"    <drake:joint name=\"{TRAIN_JOINT_NAME}\" type=\"planar\">\n"
        "      <!-- positions (x, y, theta): p_FT = (x, y, 0), R_FT = Rz(theta); 0 = start. "
        "Damping\n"
        "           N s/m (x, y) and N m s/rad (theta). -->\n"
        "      <drake:parent>train_start</drake:parent>\n"
        "      <drake:child>train</drake:child>\n"
        f"      <drake:damping>{_vec(pd, pd, p.rotational_damping)}</drake:damping>\n"
        "    </drake:joint>\n"
        "    <joint name=\"handle_weld\" type=\"fixed\">\n"
        "      <parent>train</parent>\n"
        "      <child>handle</child>\n"
        "    </joint>\n"
        "    <drake:collision_filter_group name=\"playboard_board\">\n"
        "      <drake:member>board</drake:member>\n"
        "    </drake:collision_filter_group>\n"
        "    <drake:collision_filter_group name=\"playboard_handle\">\n"
        "      <!-- The bar never touches the walls anyway; filter it for the broad phase. -->\n"
        "      <drake:member>handle</drake:member>\n"
        "      <drake:ignored_collision_filter_group>playboard_board"
        "</drake:ignored_collision_filter_group>\n"
        "    </drake:collision_filter_group>\n"
        "  </model>\n"
        "</sdf>\n")
