"""Procedural SDFormat for a Robotiq-2F-85-class parallel gripper with gel pads.

Frames (monogram notation, see README "Frames"):

- ``gripper_base`` (B): the gripper's root link, welded to the arm's ``tool_frame``.
- ``grasp_frame`` (G): the pinch point, midway between the two pad faces, ``finger_length``
  ahead of B along +z. G's z axis is the approach direction, x the finger closing axis
  (the left finger sits on +x), y completes the right-handed frame.
- ``{side}_finger`` (F): the finger's rigid backing; moves along ±x of B on a prismatic joint
  whose position q is the half opening (pad face to G, metres). The right joint mimics the left
  (``drake:mimic``) so the fingers stay symmetric, like the 2F-85's linkage.
- ``{side}_sensor_frame`` (S): fixed to the finger at the centre of the undeformed gel face,
  x along the inward pad normal (into the gel), so an undeformed marker has x = 0.
- ``{side}_pad`` (P): the gel pad body, P ≡ S when the gel is unsheared. It hangs from the finger
  through prismatic y, prismatic z and revolute x joints whose PD actuators (implicit in SAP) are
  the gel's shear and torsional stiffness. Its collision geometry is a compliant-hydroelastic box
  of depth 2·thickness centred on the backing face, so exactly ``thickness`` of gel stands out
  (Drake's box pressure field is p = E·d/thickness, d the depth below the face).
- ``{side}_cell_{c}`` (``gel.shear_model: distributed`` instead of the pad and its chain): the
  cells of a segmented pad, c = row·cells + col, each on prismatic y → z joints (a y link
  ``{side}_cell_{c}_y_link``) with springs G·A_cell/H and joint damping, carrying a box in point
  contact (stiffness E·A_cell/H); see :mod:`tacman_drake.gel_field`.
"""


from typing import Optional
import math
from dataclasses import dataclass, field

import numpy as np

from tacman_drake.gel_field import cell_centres, layer_stiffness
from tacman_drake.validation import check_int, check_nonnegative, check_positive_fields

SIDES = ("left", "right")
CHAIN_LINK_MASS = 0.001  # kg: each of the two small links of a pad's shear chain (y, then z)
SHEAR_MODELS = ("rigid", "distributed")
MARKER_FIELDS = ("rigid", "layer")


@dataclass
class GelParams:
    """Physical parameters of one gel pad (both pads share them).

    The defaults make the paper's operating point: with the default grasp force on the default
    bar handle (15 mm deep contact strip) the gel indents ΔN ≈ 0.95 mm ≈ e_n/2, and the slip ratio
    the physics gives, ΔS/ΔN at incipient slip = μ·k_n/k_s, sits above the paper's δ0 = 1.5 so
    that δ0 is a safe lower bound (see ``slip_ratio``).
    """

    width: float = 0.024
    """Pad extent along S y, m (GelSight-Mini-class 24 mm window)."""
    length: float = 0.024
    """Pad extent along S z (the approach direction), m."""
    thickness: float = 0.004
    """Exposed gel thickness H, m. ΔN = p·H/E at a marker (Drake's box pressure field)."""
    hydroelastic_modulus: float = 2.0e5
    """Hydroelastic modulus E of the gel, Pa (soft silicone, Shore 00-class)."""
    mu: float = 0.8
    """Coulomb friction coefficient gel–handle (static = dynamic), dimensionless."""
    hunt_crossley_dissipation: float = 5.0
    """Normal-contact dissipation, s/m."""
    relaxation_time: float = 0.01
    """SAP linear-dissipation relaxation time of the gel contact, s (≈ 0.01 s keeps the grasp from
    creeping; Drake's default 0.1 s creeps for seconds)."""
    shear_stiffness: float = 5000.0
    """Tangential stiffness k_s of the gel layer (pad vs backing), N/m. PD gain of the y/z joints."""
    torsional_stiffness: Optional[float] = None
    """Torsional stiffness k_θ about the pad normal, N·m/rad. None: k_s·(w² + l²)/12, the
    torsion of a uniform shear layer."""
    shear_damping_ratio: float = 1.0
    """Damping ratio of the shear/twist modes on the pad mass (gel viscosity), dimensionless."""
    pad_mass: float = 0.004
    """Mass of the moving gel + window, kg."""
    marker_rows: int = 7
    """Marker grid rows, along +z of the sensor frame S (towards the fingertip), ≥ 2."""
    marker_cols: int = 7
    """Marker grid columns, along +y of S, ≥ 2."""
    marker_spacing: float = 0.003
    """Marker pitch, m; the 7×7 grid spans 18 mm, leaving 3 mm to the pad edges."""
    shear_model: str = "rigid"
    """How the gel shears. ``rigid`` (default): one pad body on compliant y/z/twist joints, so
    every marker shears by the same rigid translation + twist. ``distributed``: the segmented
    (brush) pad of :mod:`tacman_drake.gel_field` — ``cells`` × ``cells`` bodies, each in its own
    point contact (Winkler stiffness E·A_cell/H) and on its own spring shear joints to the backing
    (the layer's foundation stiffness G·A_cell/H), so friction sticks or slips cell by cell; the
    markers show the layer's elastic response to the cells' tractions (the lattice of
    :mod:`tacman_drake.gel_field`, in-plane stiffness G·H/3). ``shear_stiffness`` and
    ``torsional_stiffness`` apply to ``rigid`` only; ``distributed`` takes ``shear_modulus``."""
    cells: int = 7
    """Cells per side of the ``distributed`` pad (cells × cells), each width/cells × length/cells
    (3.43 mm at 7)."""
    cell_mass: float = 1.0e-3
    """Mass of each ``distributed`` cell and of its y link, kg (numerical, not the gel's 50 mg
    share). SAP regularises stiction: a stuck contact creeps at a speed ∝ (friction force)·δt/m of
    the body it holds, and at 82 mg per cell the 8 N + 2 N FEM shear load crept 0.27 mm in 0.3 s;
    at 1 g it creeps 24 µm in 0.5 s, as the rigid pad does (21.5 µm). A light cell also crosses
    SAP's near-rigid limit (contact stiffness ≳ 4π²m/δt²), which cut its contact force to 38 %.
    The inertia 1 g × 1 m/s² = 1 mN is 1 % of a cell's 0.08 N shear force in that load."""
    shear_modulus: float = 6.9e4
    """Shear modulus G of the gel layer for the ``distributed`` model, Pa: E/(2(1 + ν)) with
    E = 2·10⁵ Pa and ν = 0.45, the FEM cross-check's gel (README "FEM cross-check")."""
    membrane_thickness: Optional[float] = None
    """Thickness h_m of the membrane that couples neighbouring cells in the ``distributed``
    readout, m (in-plane stiffness G·h_m; :mod:`tacman_drake.gel_field`). None: ``thickness``,
    the whole layer; a linear through-thickness profile would give thickness/3, which spreads the
    shear less than the FEM pad does (README "FEM cross-check")."""

    marker_field: str = "rigid"
    """How the ``rigid`` pad's markers show its contact. ``rigid`` (default): every marker shears by
    the pad body's translation and twist, ΔN is the contact's penetration under it. ``layer``: the
    bonded elastic layer's surface displacement under the simulated contact — its penetration,
    its hydroelastic pressure as local Coulomb limits, and the pad's shear force and twist torque on
    its joints — through the layer's influence functions (:mod:`tacman_drake.gel_layer`); the
    physics is the same."""
    poissons_ratio: float = 0.45
    """Poisson's ratio ν of the gel, for the ``layer`` marker field (the FEM cross-check's gel)."""
    layer_grid: int = 2
    """Grid nodes per marker pitch of the ``layer`` marker field, per side: 2 (default, 1.5 mm at
    the default pitch) gives a stuck 15 mm plate the FEM pad's torsional stiffness within 3 %;
    1 (the markers' own grid) is cheaper and 35 % too soft in torsion."""

    def k_theta(self) -> float:
        if self.torsional_stiffness is not None:
            return self.torsional_stiffness
        return self.shear_stiffness * (self.width**2 + self.length**2) / 12.0

    def shear_damping(self) -> float:
        return 2.0 * self.shear_damping_ratio * math.sqrt(self.shear_stiffness * self.pad_mass)

    def torsional_damping(self) -> float:
        inertia = self.pad_mass * (self.width**2 + self.length**2) / 12.0
        return 2.0 * self.shear_damping_ratio * math.sqrt(self.k_theta() * inertia)

    @property
    def distributed(self) -> bool:
        return self.shear_model == "distributed"

    def cell_size(self) -> tuple[float, float]:
        """(a_y, a_z) of a ``distributed`` cell, m."""
        return self.width / self.cells, self.length / self.cells

    def cell_stiffness(self) -> tuple[float, float, float]:
        """(k_f, k_e, k_d), N/m: a cell's foundation shear stiffness per axis and its edge and
        diagonal coupling springs (``gel_field.layer_stiffness``)."""
        return layer_stiffness(self.shear_modulus, self.thickness, self.width, self.length, self.cells,
                               self.membrane_thickness)

    def cell_damping(self) -> float:
        """Joint damping of a cell's shear joints, N·s/m: ``shear_damping_ratio`` of critical on
        the cell mass."""
        k_f = self.cell_stiffness()[0]
        return 2.0 * self.shear_damping_ratio * math.sqrt(k_f * self.cell_mass)

    def cell_normal_stiffness(self) -> float:
        """Point-contact stiffness of a ``distributed`` cell, N/m: E·a_y·a_z/H, the Winkler column
        of gel under the cell (the rigid pad's box field, p = E·d/H, over the cell's area)."""
        a_y, a_z = self.cell_size()
        return self.hydroelastic_modulus * a_y * a_z / self.thickness

    def normal_stiffness(self, contact_area: float) -> float:
        """Effective normal stiffness k_n = E·A/H of a flat contact of area A (m²), N/m."""
        return self.hydroelastic_modulus * contact_area / self.thickness

    def slip_ratio(self, contact_area: float, mu: Optional[float] = None) -> float:
        """ΔS/ΔN at incipient slip for a flat contact of area A (m²): μ·k_n/k_s (dimensionless).

        ``mu`` is the *combined* friction of the contact (Drake: 2μ₁μ₂/(μ₁+μ₂)); by default the
        gel's own μ, which is the combined value against a material of the same μ (the default
        handle). For other materials see ``tacman_drake.studies.slip.predicted_delta0``.
        """
        mu = self.mu if mu is None else mu
        return mu * self.normal_stiffness(contact_area) / self.shear_stiffness

    def validate(self) -> None:
        check_positive_fields(self, "gripper.gel.", (
            "width", "length", "thickness", "hydroelastic_modulus", "mu", "relaxation_time",
            "shear_stiffness", "pad_mass", "marker_spacing"))
        check_nonnegative("gripper.gel.hunt_crossley_dissipation", self.hunt_crossley_dissipation)
        if self.torsional_stiffness is not None and not self.torsional_stiffness > 0:
            raise ValueError("gripper.gel.torsional_stiffness must be positive or null")
        if self.marker_field not in MARKER_FIELDS:
            raise ValueError(f"gripper.gel.marker_field must be one of {', '.join(MARKER_FIELDS)}, "
                             f"got {self.marker_field!r}")
        if self.marker_field == "layer" and self.shear_model != "rigid":
            raise ValueError("gripper.gel.marker_field layer reads the rigid pad: it needs "
                             "gripper.gel.shear_model rigid (the distributed pad has its own readout)")
        if isinstance(self.layer_grid, bool) or not isinstance(self.layer_grid, int) or self.layer_grid < 1:
            raise ValueError(f"gripper.gel.layer_grid must be an integer >= 1, got {self.layer_grid!r}")
        if not (isinstance(self.poissons_ratio, (int, float)) and 0 <= self.poissons_ratio < 0.5):
            raise ValueError(f"gripper.gel.poissons_ratio must be in [0, 0.5), got {self.poissons_ratio!r}")
        if self.shear_model not in SHEAR_MODELS:
            raise ValueError(f"gripper.gel.shear_model must be one of {', '.join(SHEAR_MODELS)}, "
                             f"got {self.shear_model!r}")
        check_int("gripper.gel.cells", self.cells, 2)
        check_positive_fields(self, "gripper.gel.", ("shear_modulus", "cell_mass"))
        if self.membrane_thickness is not None and not (math.isfinite(self.membrane_thickness)
                                                        and self.membrane_thickness > 0):
            raise ValueError("gripper.gel.membrane_thickness must be positive or null, got "
                             f"{self.membrane_thickness!r}")
        if self.marker_rows < 2 or self.marker_cols < 2:
            raise ValueError("gripper.gel.marker_rows and gripper.gel.marker_cols must be >= 2")
        span_y = (self.marker_cols - 1) * self.marker_spacing
        span_z = (self.marker_rows - 1) * self.marker_spacing
        if span_y >= self.width or span_z >= self.length:
            raise ValueError("gripper.gel marker grid (marker_spacing × rows/cols) must fit inside the pad")

    def marker_positions(self) -> np.ndarray:
        """Undeformed marker positions p_PM (= p_SM at rest), shape (rows·cols, 3), metres.

        Order: marker k = row·cols + col; row runs along +z of S (towards the fingertip), col along
        +y of S; x = 0 on the gel face.
        """
        z = (np.arange(self.marker_rows) - (self.marker_rows - 1) / 2) * self.marker_spacing
        y = (np.arange(self.marker_cols) - (self.marker_cols - 1) / 2) * self.marker_spacing
        zz, yy = np.meshgrid(z, y, indexing="ij")
        return np.stack([np.zeros(zz.size), yy.ravel(), zz.ravel()], axis=1)


@dataclass
class GripperParams:
    """The parallel gripper (Robotiq 2F-85 class)."""

    finger_length: float = 0.14
    """Distance from the gripper base (tool flange) to the pinch point G along z, m."""
    stroke: float = 0.085
    """Maximum opening between the pad faces, m."""
    finger_mass: float = 0.06
    """Mass of each finger backing, kg."""
    base_mass: float = 0.8
    """Mass of the gripper body, kg (2F-85: 0.9 kg with coupling)."""
    finger_damping: float = 100.0
    """Finger joint viscous damping, N·s/m (gearbox back-drive; closing speed = F/c)."""
    max_force: float = 40.0
    """Finger actuator effort limit, N (the grasp force per finger is clamped to this)."""
    backing_thickness: float = 0.006
    """Rigid backing (acrylic + finger) behind the gel, m."""
    gel: GelParams = field(default_factory=GelParams)
    """Both gel pads' physical parameters (:class:`GelParams`)."""

    def total_mass(self) -> float:
        """Everything the arm carries, kg: body, fingers, shear-chain links and pads (a
        ``distributed`` pad's cells and their y links weigh cell_mass each)."""
        if self.gel.distributed:
            return self.base_mass + 2 * (self.finger_mass + 2 * self.gel.cells**2 * self.gel.cell_mass)
        return self.base_mass + 2 * (self.finger_mass + 2 * CHAIN_LINK_MASS + self.gel.pad_mass)

    def validate(self) -> None:
        check_positive_fields(self, "gripper.", (
            "finger_length", "stroke", "finger_mass", "base_mass", "finger_damping", "max_force",
            "backing_thickness"))
        self.gel.validate()


def _box_inertia(m: float, x: float, y: float, z: float) -> str:
    ixx = m * (y * y + z * z) / 12.0
    iyy = m * (x * x + z * z) / 12.0
    izz = m * (x * x + y * y) / 12.0
    return (f"<inertial><mass>{m:.6g}</mass><inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy>"
            f"<izz>{izz:.6g}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")


def make_gripper_sdf(params: Optional[GripperParams] = None) -> str:
    """Returns the SDFormat text of model ``gripper`` for ``params``."""
    p = params or GripperParams()
    p.validate()
    g = p.gel
    L = p.finger_length
    H = g.thickness
    tb = p.backing_thickness
    half_stroke = p.stroke / 2.0
    ks, cs = g.shear_stiffness, g.shear_damping()
    kt, ct = g.k_theta(), g.torsional_damping()
    # Tiny links of the shear chain: 1 g, 1 cm cube inertia (they only carry the pad).
    chain_inertia = _box_inertia(CHAIN_LINK_MASS, 0.01, 0.01, 0.01)
    pad_inertia = _box_inertia(g.pad_mass, 2 * H, g.width, g.length)
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by tacman_drake.gripper.make_gripper_sdf; parameters in "
        "tacman_drake/models/gripper/README.md -->",
        '<sdf version="1.9">',
        '<model name="gripper">',
        '  <link name="gripper_base">',
        f"    {_box_inertia(p.base_mass, 0.08, 0.06, 0.10)}",
        '    <visual name="body"><pose>0 0 0.05 0 0 0</pose>'
        "<geometry><box><size>0.09 0.06 0.10</size></box></geometry>"
        "<material><diffuse>0.15 0.15 0.15 1</diffuse></material></visual>",
        "  </link>",
        f'  <frame name="grasp_frame" attached_to="gripper_base"><pose>0 0 {L:.6g} 0 0 0</pose></frame>',
    ]
    for side in SIDES:
        s = 1.0 if side == "left" else -1.0
        # Finger frame F: origin at the gel face centre when q = 0 (faces touching at G), axes of B.
        # The right finger's S frame is turned π about z so that its x is the inward normal (−x_B).
        sensor_rpy = "0 0 0" if side == "left" else f"0 0 {math.pi:.17g}"
        finger_vis_x = s * (H + tb / 2.0)
        out += [
            f'  <link name="{side}_finger">',
            f'    <pose relative_to="gripper_base">0 0 {L:.6g} 0 0 0</pose>',
            f"    {_box_inertia(p.finger_mass, tb, g.width, 0.06)}",
            f'    <visual name="backing"><pose>{finger_vis_x:.6g} 0 -0.02 0 0 0</pose>'
            f"<geometry><box><size>{tb:.6g} {g.width + 0.004:.6g} {g.length + 0.04:.6g}</size></box>"
            "</geometry>"
            "<material><diffuse>0.3 0.3 0.35 1</diffuse></material></visual>",
            "  </link>",
            f'  <joint name="{side}_finger_joint" type="prismatic">',
            "    <parent>gripper_base</parent>",
            f"    <child>{side}_finger</child>",
            f"    <axis><xyz expressed_in=\"gripper_base\">{s:g} 0 0</xyz>",
            f"      <limit><lower>0</lower><upper>{half_stroke:.6g}</upper>"
            f"<effort>{p.max_force:.6g}</effort></limit>",
            f"      <dynamics><damping>{p.finger_damping:.6g}</damping></dynamics></axis>",
        ]
        if side == "right":
            out.append('    <drake:mimic joint="left_finger_joint" multiplier="1" offset="0"/>')
        out += [
            "  </joint>",
            f'  <frame name="{side}_sensor_frame" attached_to="{side}_finger">'
            f"<pose>0 0 0 {sensor_rpy}</pose></frame>",
        ]
        if g.distributed:
            out += _distributed_pad_sdf(side, g)
            continue
        # Shear chain, all frames at S.
        chain = [("shear_y", "prismatic", "0 1 0", ks, cs, 100.0),
                 ("shear_z", "prismatic", "0 0 1", ks, cs, 100.0),
                 ("twist", "revolute", "1 0 0", kt, ct, 10.0)]
        parent = f"{side}_finger"
        for name, jtype, axis, kp, kd, effort in chain:
            child = f"{side}_pad" if name == "twist" else f"{side}_{name}_link"
            inertial = pad_inertia if name == "twist" else chain_inertia
            body = [f'  <link name="{child}">', f'    <pose relative_to="{side}_sensor_frame"/>',
                    f"    {inertial}"]
            if name == "twist":
                body += _gel_geometry(g, g.width, g.length,
                                      "<drake:compliant_hydroelastic/><drake:hydroelastic_modulus>"
                                      f"{g.hydroelastic_modulus:.6g}</drake:hydroelastic_modulus>")
            body.append("  </link>")
            out += body
            out += [
                f'  <joint name="{side}_{name}_joint" type="{jtype}">',
                f"    <parent>{parent}</parent><child>{child}</child>",
                f'    <axis><xyz expressed_in="{side}_sensor_frame">{axis}</xyz>',
                f"      <limit><effort>{effort:.6g}</effort></limit></axis>",
                f'    <drake:controller_gains p="{kp:.6g}" d="{kd:.6g}"/>',
                "  </joint>",
            ]
            parent = child
    out += ["</model>", "</sdf>", ""]
    return "\n".join(out)


def _gel_geometry(g: GelParams, size_y: float, size_z: float, contact: str,
                  visual_scale: float = 1.0) -> list[str]:
    """A gel body's collision box (2H deep along S x, centred on the backing face; ``size_y`` ×
    ``size_z`` m) with the gel's dissipation and friction plus ``contact``, the one contact-model
    line (compliant hydroelastic for the rigid pad, point stiffness for a cell), and its visual
    (H deep, ``visual_scale`` × the face)."""
    H = g.thickness
    return [
        f'    <collision name="gel"><pose>{H:.6g} 0 0 0 0 0</pose>'
        f"<geometry><box><size>{2 * H:.6g} {size_y:.6g} {size_z:.6g}</size></box></geometry>",
        "      <drake:proximity_properties>",
        f"        {contact}",
        f"        <drake:hunt_crossley_dissipation>{g.hunt_crossley_dissipation:.6g}"
        "</drake:hunt_crossley_dissipation>",
        f"        <drake:relaxation_time>{g.relaxation_time:.6g}</drake:relaxation_time>",
        f"        <drake:mu_dynamic>{g.mu:.6g}</drake:mu_dynamic>"
        f"<drake:mu_static>{g.mu:.6g}</drake:mu_static>",
        "      </drake:proximity_properties>",
        "    </collision>",
        f'    <visual name="gel"><pose>{H / 2:.6g} 0 0 0 0 0</pose>'
        f"<geometry><box><size>{H:.6g} {visual_scale * size_y:.6g} {visual_scale * size_z:.6g}</size></box>"
        "</geometry>"
        "<material><diffuse>0.85 0.85 0.8 0.8</diffuse></material></visual>",
    ]


def cell_name(side: str, c: int) -> str:
    """Body name of cell c (= row·cells + col) of a ``distributed`` pad."""
    return f"{side}_cell_{c}"


def pad_body_names(gel: GelParams, side: str) -> list[str]:
    """The bodies that carry a pad's gel: ``{side}_pad`` (rigid) or its cells (distributed)."""
    if gel.distributed:
        return [cell_name(side, c) for c in range(gel.cells**2)]
    return [f"{side}_pad"]


def reference_pad_body_name(gel: GelParams, side: str) -> str:
    """The one body that stands for a pad's contact (e.g. to measure slip against the handle):
    ``{side}_pad``, or the centre cell of a distributed pad (row and col cells // 2)."""
    if gel.distributed:
        return cell_name(side, (gel.cells // 2) * gel.cells + gel.cells // 2)
    return f"{side}_pad"


def _distributed_pad_sdf(side: str, g: GelParams) -> list[str]:
    """SDFormat of one segmented pad: per cell a y link and the cell body, on prismatic y → z
    joints from the finger with springs k_f = G·a_y·a_z/H and joint damping (both handled by
    the plant: the spring as a force element, the damping implicitly by SAP), the cell's box 2H
    deep centred on the backing face (its body frame at the cell's face centre in S), in point
    contact with stiffness E·a_y·a_z/H (the Winkler column under the cell)."""
    H = g.thickness
    a_y, a_z = g.cell_size()
    m = g.cell_mass
    k_f = g.cell_stiffness()[0]
    d_f = g.cell_damping()
    k_n = g.cell_normal_stiffness()
    inertia = _box_inertia(m, 2 * H, a_y, a_z)
    out = []
    for c, (y, z) in enumerate(cell_centres(g.width, g.length, g.cells)):
        cell = cell_name(side, c)
        link = f"{cell}_y_link"
        out += [
            f'  <link name="{link}"><pose relative_to="{side}_sensor_frame">0 {y:.9g} {z:.9g} 0 0 0</pose>'
            f"{inertia}</link>",
            f'  <link name="{cell}"><pose relative_to="{side}_sensor_frame">0 {y:.9g} {z:.9g} 0 0 0</pose>',
            f"    {inertia}",
            *_gel_geometry(g, a_y, a_z,
                           f"<drake:point_contact_stiffness>{k_n:.6g}</drake:point_contact_stiffness>",
                           visual_scale=0.96),
            "  </link>",
        ]
        for name, parent, child, axis in (("shear_y", f"{side}_finger", link, "0 1 0"),
                                          ("shear_z", link, cell, "0 0 1")):
            out += [
                f'  <joint name="{cell}_{name}_joint" type="prismatic">',
                f"    <parent>{parent}</parent><child>{child}</child>",
                f'    <axis><xyz expressed_in="{side}_sensor_frame">{axis}</xyz>',
                f"      <dynamics><damping>{d_f:.6g}</damping><spring_reference>0</spring_reference>"
                f"<spring_stiffness>{k_f:.6g}</spring_stiffness></dynamics></axis>",
                "  </joint>",
            ]
    # Neighbouring cells' boxes share faces: the layer is continuous, so they must not collide.
    out.append(f'  <drake:collision_filter_group name="{side}_gel_cells">')
    out += [f"    <drake:member>{cell_name(side, c)}</drake:member>" for c in range(g.cells**2)]
    out += [f"    <drake:ignored_collision_filter_group>{side}_gel_cells"
            "</drake:ignored_collision_filter_group>",
            "  </drake:collision_filter_group>"]
    return out


def write_default_sdf(directory):
    """Writes ``gripper.sdf`` for the default parameters into ``directory``; returns its path."""
    from pathlib import Path

    path = Path(directory) / "gripper.sdf"
    path.write_text(make_gripper_sdf(GripperParams()))
    return path
