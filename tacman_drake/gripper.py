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
"""


from typing import Optional
import math
from dataclasses import dataclass, field

import numpy as np

from tacman_drake.validation import check_positive

SIDES = ("left", "right")
CHAIN_LINK_MASS = 0.001  # kg: each of the two small links of a pad's shear chain (y, then z)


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
    marker_cols: int = 7
    marker_spacing: float = 0.003
    """Marker pitch, m; the 7×7 grid spans 18 mm, leaving 3 mm to the pad edges."""

    def k_theta(self) -> float:
        if self.torsional_stiffness is not None:
            return self.torsional_stiffness
        return self.shear_stiffness * (self.width**2 + self.length**2) / 12.0

    def shear_damping(self) -> float:
        return 2.0 * self.shear_damping_ratio * math.sqrt(self.shear_stiffness * self.pad_mass)

    def torsional_damping(self) -> float:
        inertia = self.pad_mass * (self.width**2 + self.length**2) / 12.0
        return 2.0 * self.shear_damping_ratio * math.sqrt(self.k_theta() * inertia)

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
        check_positive(self, "gripper.gel.", ("width", "length", "thickness", "hydroelastic_modulus", "mu",
                     "relaxation_time", "shear_stiffness", "pad_mass", "marker_spacing"))
        if self.hunt_crossley_dissipation < 0:
            raise ValueError("gripper.gel.hunt_crossley_dissipation must be >= 0")
        if self.torsional_stiffness is not None and not self.torsional_stiffness > 0:
            raise ValueError("gripper.gel.torsional_stiffness must be positive or null")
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

    def total_mass(self) -> float:
        """Everything the arm carries, kg: body, fingers, shear-chain links and pads."""
        return self.base_mass + 2 * (self.finger_mass + 2 * CHAIN_LINK_MASS + self.gel.pad_mass)

    def validate(self) -> None:
        check_positive(self, "gripper.", ("finger_length", "stroke", "finger_mass", "base_mass", "finger_damping",
                     "max_force", "backing_thickness"))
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
        "<!-- Generated by tacman_drake.gripper.make_gripper_sdf; parameters in tacman_drake/models/gripper/README.md -->",
        '<sdf version="1.9">',
        '<model name="gripper">',
        '  <link name="gripper_base">',
        f"    {_box_inertia(p.base_mass, 0.08, 0.06, 0.10)}",
        '    <visual name="body"><pose>0 0 0.05 0 0 0</pose><geometry><box><size>0.09 0.06 0.10</size></box></geometry>'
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
            f"<geometry><box><size>{tb:.6g} {g.width + 0.004:.6g} {g.length + 0.04:.6g}</size></box></geometry>"
            "<material><diffuse>0.3 0.3 0.35 1</diffuse></material></visual>",
            "  </link>",
            f'  <joint name="{side}_finger_joint" type="prismatic">',
            "    <parent>gripper_base</parent>",
            f"    <child>{side}_finger</child>",
            f"    <axis><xyz expressed_in=\"gripper_base\">{s:g} 0 0</xyz>",
            f"      <limit><lower>0</lower><upper>{half_stroke:.6g}</upper><effort>{p.max_force:.6g}</effort></limit>",
            f"      <dynamics><damping>{p.finger_damping:.6g}</damping></dynamics></axis>",
        ]
        if side == "right":
            out.append('    <drake:mimic joint="left_finger_joint" multiplier="1" offset="0"/>')
        out += [
            "  </joint>",
            f'  <frame name="{side}_sensor_frame" attached_to="{side}_finger"><pose>0 0 0 {sensor_rpy}</pose></frame>',
        ]
        # Shear chain, all frames at S.
        chain = [("shear_y", "prismatic", "0 1 0", ks, cs, 100.0),
                 ("shear_z", "prismatic", "0 0 1", ks, cs, 100.0),
                 ("twist", "revolute", "1 0 0", kt, ct, 10.0)]
        parent = f"{side}_finger"
        for name, jtype, axis, kp, kd, effort in chain:
            child = f"{side}_pad" if name == "twist" else f"{side}_{name}_link"
            inertial = pad_inertia if name == "twist" else chain_inertia
            body = [f'  <link name="{child}">', f'    <pose relative_to="{side}_sensor_frame"/>', f"    {inertial}"]
            if name == "twist":
                body += [
                    f'    <collision name="gel"><pose>{H:.6g} 0 0 0 0 0</pose>'
                    f"<geometry><box><size>{2 * H:.6g} {g.width:.6g} {g.length:.6g}</size></box></geometry>",
                    "      <drake:proximity_properties>",
                    f"        <drake:compliant_hydroelastic/><drake:hydroelastic_modulus>{g.hydroelastic_modulus:.6g}</drake:hydroelastic_modulus>",
                    f"        <drake:hunt_crossley_dissipation>{g.hunt_crossley_dissipation:.6g}</drake:hunt_crossley_dissipation>",
                    f"        <drake:relaxation_time>{g.relaxation_time:.6g}</drake:relaxation_time>",
                    f"        <drake:mu_dynamic>{g.mu:.6g}</drake:mu_dynamic><drake:mu_static>{g.mu:.6g}</drake:mu_static>",
                    "      </drake:proximity_properties>",
                    "    </collision>",
                    f'    <visual name="gel"><pose>{H / 2:.6g} 0 0 0 0 0</pose>'
                    f"<geometry><box><size>{H:.6g} {g.width:.6g} {g.length:.6g}</size></box></geometry>"
                    "<material><diffuse>0.85 0.85 0.8 0.8</diffuse></material></visual>",
                ]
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


def write_default_sdf(directory):
    """Writes ``gripper.sdf`` for the default parameters into ``directory``; returns its path."""
    from pathlib import Path

    path = Path(directory) / "gripper.sdf"
    path.write_text(make_gripper_sdf(GripperParams()))
    return path
