"""Procedural SDFormat (1.9) articulated objects: a drawer and hinged doors.

Every object is one SDF ``<model>`` named after its kind, made of three links:

``carcass``
    The cabinet body behind the front: five thin *visual-only* boxes (back,
    two sides, top, bottom). It is welded to the world inside the SDF
    (``<joint type="fixed"><parent>world</parent>...``), so the file can be
    added to a plant as is.
``drawer`` / ``door``
    The moving part. It carries the front panel visual (and, for the drawer,
    an open-topped box visual) and the mass/inertia of the moving part. It has
    no collision geometry.
``handle``
    A straight bar, welded to the moving link, with the only collision
    geometry of the model: a rigid-hydroelastic box. Two visual-only posts
    join the bar to the front.

World convention: z up; the robot stands at the origin looking along +x;
"left" is +y from the robot's view. The front's *outer* face (the face that
looks at the robot) is the plane x = ``x_front``; the carcass is behind it
(larger x). The handle is centred on the front and stands off it towards the
robot (−x).

All link frames are parallel to the world frame in the closed state (q = 0):

* ``carcass`` and the moving link have their origin at the centre of the
  front's outer face, (x_front, y_center, z_center).
* ``handle`` has its origin at the bar centre,
  (x_front − standoff, y_center, z_center); the named frame ``handle_frame``
  (attached to ``handle``) coincides with it.

Joint conventions (positive q always = opening, limits [0, upper]):

* ``drawer``: prismatic ``drawer_joint`` along world −x (towards the robot),
  upper limit ``travel`` [m].
* ``cabinet_left``: revolute ``door_joint`` about a vertical axis through the
  front's left (+y) edge, in the outer face plane; axis −z.
* ``cabinet_right``: same on the right (−y) edge; axis +z.
* ``cabinet_bottom``: horizontal axis along y through the front's bottom
  edge, in the outer face plane (an oven door); axis −y.

Revolute upper limit is ``max_angle`` [rad]. The joints are passive: the SDF
sets ``<effort>0</effort>`` so Drake creates no actuator for them.

The only thing that differs between the revolute kinds is the hinge
placement, see :data:`_HINGES`.

Base mount (``ObjectParams.base_mount``; the obsolescent-prior experiment, Fig. 10):

* ``"welded"`` (default): the carcass is welded to the world, as above.
* ``"sliding"``: the carcass is a free body of mass ``base_mass`` standing on a
  support (a rigid table top, link ``support``, welded to the world, raised by the
  feet's static sag so the carcass rests in its nominal pose) on four ball feet (point contact,
  Coulomb friction ``base_mu``), so a push moves it only once it overcomes the friction, and it
  stays where it slid to. It translates in x, y, z and yaws (a prismatic-z joint
  ``base_z`` from the world to a light link ``base_lift``, then a planar joint
  ``base_planar`` (x, y, yaw) to the carcass; roll and pitch are locked: the
  cabinet is taken not to tip). All four mount positions are 0 in the nominal
  resting pose, so the object's kinematic model (:class:`ObjectKinematics`) and
  its progress (the primary joint, *relative to the carcass*) are unchanged.
  ``base_push`` describes an external push on the carcass (the environment, e.g.
  a person bumping the cabinet); the station applies it as an
  ``ExternallyAppliedSpatialForce`` (tacman_drake.station.BasePush).
"""

from dataclasses import fields
import math
from pathlib import Path

from tacman_drake.objects.params import (
    CARCASS_WALL,
    DRAWER_GAP,
    DRAWER_WALL,
    ObjectParams,
    hinge_line,
    joint_name,
    moving_link_name,
)
from tacman_drake.objects.handle import HANDLE_COLOR, HANDLE_MASS, handle_link_body
from tacman_drake.objects.playboard import make_playboard_sdf
from tacman_drake.objects.sdf_text import box_visual as _box_visual, fmt as _f, vec as _vec
from tacman_drake.objects.sdf_text import inertial_box as _inertial

__all__ = ["DEFAULT_SDF_KINDS", "make_object_sdf", "write_default_sdfs"]

# Mass of the ice machine's slider link (the carriage between the two coupled joints) [kg].
_SLIDER_MASS = 0.05
# Purely cosmetic dimensions of the visual-only geometry [m] (the walls': objects.params).

_CARCASS_MASS = 1.0  # [kg] irrelevant: the carcass is welded to the world

# The sliding mount (base_mount = "sliding"). Ball feet under the carcass's bottom corners and a
# rigid support, both rigid point-contact geometry (no hydroelastic properties, so
# hydroelastic_with_fallback makes point contact).
_FOOT_RADIUS = 0.005  # [m]
_FOOT_INSET = 0.02  # [m] foot centre in from the carcass's edges (x and y)
# [N/m] drake:point_contact_stiffness of the handle bar: rigid. Used only by point contacts, i.e.
# the cells of a distributed gel pad (gripper.gel.shear_model), whose Winkler stiffness E·A_cell/H
# (≈ 600 N/m) it meets in series; the rigid pad meets the bar hydroelastically and never uses it.
HANDLE_POINT_CONTACT_STIFFNESS = 1.0e8

# [N/m] drake:point_contact_stiffness of feet and support (the pair combines in series:
# 5e5 N/m per foot): a 20 kg carcass sags 0.1 mm, stiff compared with the grasp (≈ 1e4 N/m).
_BASE_CONTACT_STIFFNESS = 1.0e6
_BASE_CONTACT_DISSIPATION = 10.0  # [s/m] drake:hunt_crossley_dissipation (non-SAP solvers)
_BASE_RELAXATION_TIME = 0.002  # [s] drake:relaxation_time (SAP's dissipation; pair values add)
_SUPPORT_MARGIN = 0.10  # [m] the support extends this far beyond the carcass footprint
_SUPPORT_THICKNESS = 0.04  # [m]
_BASE_LIFT_MASS = 0.1  # [kg] the link between the base's z and planar joints
_COLOR_SUPPORT = "0.45 0.45 0.47 1"

_COLOR_CARCASS = "0.55 0.42 0.30 1"
_COLOR_FRONT = "0.80 0.70 0.55 1"
_COLOR_DRAWER_BOX = "0.70 0.60 0.45 1"



# ----------------------------------------------------------------------------
# SDF text helpers.






# ----------------------------------------------------------------------------
# Links. All coordinates below are in the link's own frame; link frames are
# parallel to world at q = 0. The carcass and moving link origin O is the
# centre of the front's outer face; +x points into the cabinet.


def _open_box(prefix: str, x0: float, size: tuple, wall: float, color: str, ind: str, top: bool) -> str:
    """Visual walls (thickness ``wall``, m) of a box of outer ``size`` (m) open towards −x, its
    open face at x = x0: back, left, right, bottom and (``top``) top."""
    lx, ly, lz = size
    xm = x0 + lx / 2
    walls = [("back", (x0 + lx - wall / 2, 0, 0), (wall, ly, lz)),
             ("left", (xm, ly / 2 - wall / 2, 0), (lx, wall, lz)),
             ("right", (xm, -ly / 2 + wall / 2, 0), (lx, wall, lz)),
             ("bottom", (xm, 0, -lz / 2 + wall / 2), (lx, ly - 2 * wall, wall))]
    if top:
        walls.append(("top", (xm, 0, lz / 2 - wall / 2), (lx, ly - 2 * wall, wall)))
    return "".join(_box_visual(prefix + name, c, sz, color, ind) for name, c, sz in walls)


def _carcass_link(p: ObjectParams) -> str:
    w, h, t, d = (p.front_width, p.front_height, p.front_thickness,
                  p.carcass_depth)
    c = CARCASS_WALL
    x0 = t  # the carcass starts right behind the (overlay) front panel
    xm = x0 + d / 2  # mid-depth of the carcass
    ind = "      "
    vis = _open_box("", x0, (d, w, h), c, _COLOR_CARCASS, ind, top=True)
    if p.kind == "vise":  # the vise body: one block behind the crank
        vis = _box_visual("vise_body", (xm, 0, 0), (d, 0.12, 0.10), _COLOR_CARCASS, ind)
    if p.base_mount == "sliding":
        inertial = _inertial(
            p.base_mass, (xm, 0, 0), (d, w, h),
            "Carcass: solid box over its envelope (base_mount sliding: a free body).", ind)
        return (
            "    <link name=\"carcass\">\n"
            "      <!-- Origin: centre of the front's outer face (closed). Visual walls; "
            "the only\n"
            "           collision geometry is the four ball feet. -->\n"
            f"      <pose>{_vec(p.x_front, p.y_center, p.z_center)} 0 0 0</pose>\n"
            f"{inertial}{vis}{_feet(p, ind)}"
            "    </link>\n")
    inertial = _inertial(
        _CARCASS_MASS, (xm, 0, 0), (d, w, h),
        "Carcass inertia is irrelevant (welded to world); nominal values.",
        ind)
    return (
        "    <link name=\"carcass\">\n"
        "      <!-- Origin: centre of the front's outer face (closed). "
        "Visual only, no collision. -->\n"
        f"      <pose>{_vec(p.x_front, p.y_center, p.z_center)} 0 0 0</pose>\n"
        f"{inertial}{vis}"
        "    </link>\n")


def _point_contact(mu: float, ind: str) -> str:
    return (
        f"{ind}  <drake:proximity_properties>\n"
        f"{ind}    <drake:point_contact_stiffness>{_f(_BASE_CONTACT_STIFFNESS)}"
        "</drake:point_contact_stiffness>\n"
        f"{ind}    <drake:hunt_crossley_dissipation>{_f(_BASE_CONTACT_DISSIPATION)}"
        "</drake:hunt_crossley_dissipation>\n"
        f"{ind}    <drake:relaxation_time>{_f(_BASE_RELAXATION_TIME)}</drake:relaxation_time>\n"
        f"{ind}    <drake:mu_dynamic>{_f(mu)}</drake:mu_dynamic>\n"
        f"{ind}    <drake:mu_static>{_f(mu)}</drake:mu_static>\n"
        f"{ind}  </drake:proximity_properties>\n")


def _feet(p: ObjectParams, ind: str) -> str:
    """Four ball feet at the carcass's bottom corners (carcass frame), touching the support's top
    (z = −front_height / 2) at rest."""
    t, d, w, h = p.front_thickness, p.carcass_depth, p.front_width, p.front_height
    r, e = _FOOT_RADIUS, _FOOT_INSET
    out = ""
    corners = [(t + e, w / 2 - e), (t + e, -(w / 2 - e)), (t + d - e, w / 2 - e),
               (t + d - e, -(w / 2 - e))]
    for k, (x, y) in enumerate(corners):
        out += (
            f"{ind}<collision name=\"foot_{k}\">\n"
            f"{ind}  <pose>{_vec(x, y, -h / 2 + r)} 0 0 0</pose>\n"
            f"{ind}  <geometry><sphere><radius>{_f(r)}</radius></sphere></geometry>\n"
            f"{_point_contact(p.base_mu, ind)}"
            f"{ind}</collision>\n")
    return out


def _base_sag(p: ObjectParams) -> float:
    """How far the feet sink into the support under the object's weight [m]: the support's top
    is raised by this much, so that the carcass rests at base_z = 0 (the nominal pose, where the
    kinematic model and the initial grasp put the handle). The point-contact stiffnesses of foot
    and support combine in series (k/2 each, Drake); the weight is split evenly over the four
    feet (roll and pitch are locked)."""
    mass = p.base_mass + p.resolved_moving_mass + HANDLE_MASS + _BASE_LIFT_MASS
    if p.kind == "ice_machine":
        mass += _SLIDER_MASS
    return 9.81 * mass / (4 * _BASE_CONTACT_STIFFNESS / 2)


def _base_mount(p: ObjectParams) -> str:
    """How the carcass is held: a weld to the world, or the sliding mount (support, lift link,
    base_z and base_planar joints)."""
    if p.base_mount == "welded":
        return ("    <joint name=\"carcass_weld\" type=\"fixed\">\n"
                "      <parent>world</parent>\n"
                "      <child>carcass</child>\n"
                "    </joint>\n")
    t, d, w, h = p.front_thickness, p.carcass_depth, p.front_width, p.front_height
    m, T = _SUPPORT_MARGIN, _SUPPORT_THICKNESS
    size = (t + d + 2 * m, w + 2 * m, T)
    sag = _base_sag(p)
    center = (p.x_front + (t + d) / 2, p.y_center, p.z_center - h / 2 + sag - T / 2)
    ind = "      "
    lift_inertial = _inertial(_BASE_LIFT_MASS, (0, 0, 0), (0.02, 0.02, 0.02),
                              "Lift link between the base's z and planar joints: a small cube.", ind)
    return (
        "    <link name=\"support\">\n"
        "      <!-- A rigid table top under the carcass; its top face is the feet's static sag\n"
        f"           ({_f(sag * 1e3)} mm) above the carcass's bottom face, so base_z = 0 at rest. -->\n"
        f"      <pose>{_vec(*center)} 0 0 0</pose>\n"
        f"{ind}<collision name=\"support_top\">\n"
        f"{ind}  <geometry><box><size>{_vec(*size)}</size></box></geometry>\n"
        f"{_point_contact(p.base_mu, ind)}"
        f"{ind}</collision>\n"
        f"{ind}<visual name=\"support_visual\">\n"
        f"{ind}  <geometry><box><size>{_vec(*size)}</size></box></geometry>\n"
        f"{ind}  <material><diffuse>{_COLOR_SUPPORT}</diffuse></material>\n"
        f"{ind}</visual>\n"
        "    </link>\n"
        "    <joint name=\"support_weld\" type=\"fixed\">\n"
        "      <parent>world</parent>\n"
        "      <child>support</child>\n"
        "    </joint>\n"
        "    <link name=\"base_lift\">\n"
        f"      <pose>{_vec(p.x_front, p.y_center, p.z_center)} 0 0 0</pose>\n"
        f"{lift_inertial}"
        "    </link>\n"
        "    <joint name=\"base_z\" type=\"prismatic\">\n"
        "      <!-- The carcass rises and sinks on its feet (the contact carries its weight). -->\n"
        "      <parent>world</parent>\n"
        "      <child>base_lift</child>\n"
        "      <axis><xyz>0 0 1</xyz><dynamics><damping>0</damping></dynamics></axis>\n"
        "    </joint>\n"
        "    <drake:joint name=\"base_planar\" type=\"planar\">\n"
        "      <!-- (x, y, yaw) of the carcass in the horizontal plane; 0 = resting where placed. "
        "No\n"
        "           damping (N s/m, N s/m, N m s/rad): the feet's friction holds it. -->\n"
        "      <drake:parent>base_lift</drake:parent>\n"
        "      <drake:child>carcass</drake:child>\n"
        "      <drake:damping>0 0 0</drake:damping>\n"
        "    </drake:joint>\n")


def _drawer_box(p: ObjectParams):
    """Outer dimensions (lx, ly, lz) and centre of the drawer box visual."""
    w, h, t = p.front_width, p.front_height, p.front_thickness
    c, g = CARCASS_WALL, DRAWER_GAP
    lx = p.carcass_depth - c - g
    ly = w - 2 * (c + g)
    lz = h - 2 * (c + g)
    center = (t + lx / 2, 0.0, 0.0)
    return (lx, ly, lz), center


def _moving_link(p: ObjectParams) -> str:
    name = moving_link_name(p.kind)
    w, h, t = p.front_width, p.front_height, p.front_thickness
    m = p.resolved_moving_mass
    ind = "      "
    vis = _box_visual("front", (t / 2, 0, 0), (t, w, h), _COLOR_FRONT, ind)
    if p.kind == "drawer":
        (bx, by, bz), (cx, _, _) = _drawer_box(p)
        dw = DRAWER_WALL
        vis += _open_box("box_", cx - bx / 2, (bx, by, bz), dw, _COLOR_DRAWER_BOX, ind, top=False)
        # Envelope of front panel + drawer box, x in [0, t + bx].
        lx = t + bx
        inertial = _inertial(
            m, (lx / 2, 0, 0), (lx, w, h),
            "Drawer: solid box over the envelope of front + box. Only the "
            "mass matters\n" + ind + "     to the dynamics (the prismatic "
            "joint forbids rotation).", ind)
    elif p.kind == "vise":
        r = p.crank_radius
        # The crank: a flat arm from the screw axis up to the bar (the front plane x in
        # [0, t]) and a spindle running into the vise body. Its centroid sits below the axis
        # so that crank + handle balance on the axis: gravity puts no torque on the screw.
        vis = "".join([
            _box_visual("crank_arm", (t / 2, 0, r / 2), (t, 0.02, r + 0.02), _COLOR_FRONT, ind),
            _box_visual("spindle", (t + p.carcass_depth / 2, 0, 0),
                        (p.carcass_depth, 0.02, 0.02), HANDLE_COLOR, ind),
        ])
        z_com = -HANDLE_MASS * r / m
        inertial = _inertial(
            m, (t / 2, 0, z_com), (t, 2 * r, 2 * r),
            "Crank: solid box (t, 2r, 2r) like a hand wheel; centroid at z = -m_handle r / m "
            "so\n" + ind + "     crank + handle are balanced on the screw axis.", ind)
    else:
        inertial = _inertial(
            m, (t / 2, 0, 0), (t, w, h),
            "Door: solid box of the front panel, centroid at the panel "
            "centre.", ind)
    slider = ""
    if p.kind == "ice_machine":
        slider = (
            "    <link name=\"slider\">\n"
            "      <!-- Carriage between the coupled slide and tilt joints. -->\n"
            f"      <pose>{_vec(p.x_front, p.y_center, p.z_center)} 0 0 0</pose>\n"
            + _inertial(_SLIDER_MASS, (0, 0, 0), (0.02, 0.02, 0.02),
                        "Slider: small solid cube.", ind)
            + "    </link>\n")
    return slider + (
        f"    <link name=\"{name}\">\n"
        "      <!-- Origin: centre of the front's outer face (closed). "
        "No collision. -->\n"
        f"      <pose>{_vec(p.x_front, p.y_center, p.z_center)} 0 0 0</pose>\n"
        f"{inertial}{vis}"
        "    </link>\n")


def _handle_link(p: ObjectParams) -> str:
    hp = p.handle
    x = p.x_front - hp.standoff
    dy, dz = p.resolved_handle_offset
    roll = math.pi / 2 if hp.orientation == "vertical" else 0.0
    return (
        "    <link name=\"handle\">\n"
        "      <!-- Origin: bar centre; x into the object, y along the bar, z the pinch "
        "direction\n"
        "           (parallel to world when closed, rolled +90 deg about x if vertical). "
        "-->\n"
        f"      <pose>{_vec(x, p.y_center + dy, p.z_center + dz)} {_f(roll)} 0 0</pose>\n"
        f"{handle_link_body(hp, '      ', HANDLE_POINT_CONTACT_STIFFNESS)}"
        "    </link>\n")


def _joint(name: str, jtype: str, parent: str, child: str, origin: tuple, axis: tuple,
           lower: float, upper: float, damping: float, units: str, comment: str,
           extra: str = "") -> str:
    limit = ("" if not math.isfinite(upper) else
             "        <limit>\n"
             f"          <lower>{_f(lower)}</lower>\n"
             f"          <upper>{_f(upper)}</upper>\n"
             "          <!-- effort 0: passive joint, Drake adds no actuator. -->\n"
             "          <effort>0</effort>\n"
             "        </limit>\n")
    return (
        f"    <joint name=\"{name}\" type=\"{jtype}\">\n"
        f"      <!-- {comment} -->\n"
        f"      <parent>{parent}</parent>\n"
        f"      <child>{child}</child>\n"
        f"      <pose relative_to=\"{child}\">{_vec(*origin)} 0 0 0</pose>\n"
        "      <axis>\n"
        f"        <xyz expressed_in=\"__model__\">{_vec(*axis)}</xyz>\n"
        f"{limit}"
        "        <dynamics>\n"
        f"          <damping>{_f(damping)}</damping>"
        f"  <!-- {units} -->\n"
        "        </dynamics>\n"
        "      </axis>\n"
        f"{extra}"
        "    </joint>\n")


def _main_joint(p: ObjectParams) -> str:
    name = joint_name(p.kind)
    child = moving_link_name(p.kind)
    if p.kind == "drawer":
        return _joint(name, "prismatic", "carcass", child, (0, 0, 0), (-1, 0, 0), 0.0,
                      p.travel, p.resolved_joint_damping, "N s/m",
                      "Prismatic along world -x: q > 0 pulls the drawer out towards the robot.")
    if p.kind == "ice_machine":
        h = p.front_height
        slide = _joint(name, "prismatic", "carcass", "slider", (0, 0, 0), (-1, 0, 0), 0.0,
                       p.travel, p.resolved_joint_damping, "N s/m",
                       "Slide: the lid's carriage comes out towards the robot (-x); its "
                       "position is the progress.")
        mimic = (f"      <drake:mimic joint=\"{name}\" multiplier=\"{_f(p.slide_tilt_ratio)}\" "
                 "offset=\"0\"/>\n")
        # The tilt axis runs along the lid's top edge on its back face (x = t): lid and handle
        # hang in front of it, so gravity holds the lid closed against its limits.
        tilt = _joint("lid_tilt", "revolute", "slider", child, (p.front_thickness, 0, h / 2),
                      (0, 1, 0), 0.0,
                      p.max_angle, 0.0, "N m s/rad",
                      "Tilt about the lid's top edge (bottom swings towards the robot), coupled "
                      "to the slide: q_tilt = slide_tilt_ratio * q_slide.", extra=mimic)
        return slide + tilt
    if p.kind == "vise":
        extra = f"      <screw_thread_pitch>{_f(p.screw_pitch)}</screw_thread_pitch>\n"
        # ScrewJoint: q is the turn [rad]; the crank advances pitch * q / (2 pi) along -x.
        return _joint(name, "screw", "carcass", child, (0, 0, 0), (-1, 0, 0), 0.0, math.inf,
                      p.resolved_joint_damping, "N m s/rad",
                      "Screw about world -x through the front centre: turning the crank "
                      "(q > 0 moves the bar towards +y) advances it towards the robot.",
                      extra=extra)
    p_WO, axis = hinge_line(p)
    origin = (0.0, p_WO[1] - p.y_center, p_WO[2] - p.z_center)
    return _joint(name, "revolute", "carcass", child, origin, axis, 0.0, p.max_angle,
                  p.resolved_joint_damping, "N m s/rad",
                  f"Revolute hinge ({p.kind}) in the front's outer face plane; q > 0 swings "
                  "the free edge towards the robot.")


def make_object_sdf(params: ObjectParams) -> str:
    """Returns the SDFormat 1.9 text of one model named ``params.kind``."""
    if not isinstance(params, ObjectParams):
        raise TypeError(f"expected ObjectParams, got {type(params)}")
    params.validate()
    p = params
    if p.kind == "playboard":
        return make_playboard_sdf(p.resolved_playboard)
    child = moving_link_name(p.kind)
    header_lines = [
        f"Generated by tacman_drake.objects.make_object_sdf (kind={p.kind!r})."
        " Do not edit by hand.",
        "Parameters: " + ", ".join(
            f"{f.name}={getattr(p, f.name)!r}" for f in fields(p)
            if f.name not in ("handle", "playboard")
            and not (p.base_mount == "welded" and f.name.startswith("base_"))),
        "Handle: " + ", ".join(
            f"{f.name}={getattr(p.handle, f.name)!r}"
            for f in fields(p.handle)),
    ]
    header = "".join(f"  <!-- {line} -->\n" for line in header_lines)
    version = "1.10" if p.kind == "vise" else "1.9"  # <screw_thread_pitch> is SDFormat 1.10
    return (
        "<?xml version=\"1.0\"?>\n"
        f"<sdf version=\"{version}\" xmlns:drake=\"http://drake.mit.edu\">\n"
        f"{header}"
        f"  <model name=\"{p.kind}\">\n"
        f"{_carcass_link(p)}"
        f"{_moving_link(p)}"
        f"{_handle_link(p)}"
        "    <frame name=\"handle_frame\" attached_to=\"handle\">\n"
        "      <pose relative_to=\"handle\">0 0 0 0 0 0</pose>\n"
        "    </frame>\n"
        f"{_base_mount(p)}"
        f"{_main_joint(p)}"
        "    <joint name=\"handle_weld\" type=\"fixed\">\n"
        f"      <parent>{child}</parent>\n"
        "      <child>handle</child>\n"
        "    </joint>\n"
        "  </model>\n"
        "</sdf>\n")


#: Kinds whose default SDF is committed under tacman_drake/models/objects/.
DEFAULT_SDF_KINDS = ("drawer", "cabinet_left")


def write_default_sdfs(directory: str | Path,
                       kinds: tuple = DEFAULT_SDF_KINDS) -> list:
    """Writes ``<kind>.sdf`` for the default parameters; returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind in kinds:
        path = directory / f"{kind}.sdf"
        path.write_text(make_object_sdf(ObjectParams(kind=kind)))
        paths.append(path)
    return paths
