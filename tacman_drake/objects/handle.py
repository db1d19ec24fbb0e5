"""The handle bar every object carries: the only collision geometry the gripper touches."""

from dataclasses import dataclass

from tacman_drake.objects.sdf_text import box_visual, fmt, inertial_box, vec
from tacman_drake.validation import check_nonnegative, check_positive

#: Handle bar orientations on a front (see HandleParams.orientation).
HANDLE_ORIENTATIONS = ("horizontal", "vertical")

HANDLE_MASS = 0.05
"""Mass of the handle link (bar + posts), kg."""
POST_SIDE = 0.008
"""Square cross-section of the handle's visual-only posts, m."""
POST_INSET = 0.015
"""Post centre distance from each bar end, m."""
HANDLE_COLOR = "0.25 0.25 0.28 1"
"""RGBA of the bar and posts."""








@dataclass
class HandleParams:
    """A straight bar handle: one rigid box plus two visual-only posts.
    """

    length: float = 0.12
    """Bar length along the front's width (world y) [m]."""
    depth: float = 0.015
    """Bar size along world x, the direction the robot pulls [m]."""
    height: float = 0.020
    """Bar size along world z [m]; the dimension a parallel gripper pinches from above and below."""
    standoff: float = 0.040
    """Distance from the front's outer face to the bar centre, along −x [m]. Must exceed ``depth / 2``
    so the bar clears the front (the gap is bridged by the visual posts)."""
    mu: float = 0.8
    """Coulomb friction coefficient of the bar, used as both static and dynamic friction [-]. Drake
    combines it with the other body's coefficient as 2·mu1·mu2 / (mu1 + mu2)."""
    mesh_resolution_hint: float = 0.001
    """``drake:mesh_resolution_hint`` [m]. Drake needs it for rigid hydroelastic curved shapes; for a
    box it is accepted but ignored (a box's rigid mesh is exact). Kept so that the bar could be
    swapped for a cylinder/capsule."""
    hunt_crossley_dissipation: float = 10.0
    """``drake:hunt_crossley_dissipation`` [s/m]. Drake combines dissipations weighted by stiffness, so
    against a compliant-hydroelastic finger pad the pad's value dominates and this one barely
    matters; it matters for point-contact fallback (rigid vs rigid). 10 s/m is a damped, non-bouncy
    choice."""
    relaxation_time: float = 0.0
    """SAP's ``drake:relaxation_time`` of the bar [s]. SAP adds the two bodies' values, so the handle's
    own must be small as well: Drake's default (0.1 s) makes a grasp creep for seconds."""
    orientation: str = "horizontal"
    """``"horizontal"`` (bar along world y, pinched from above and below) or ``"vertical"`` (bar along
    world z, pinched from the sides; the handle frame is the horizontal one rolled +90° about x, and
    the grasp rolls with it)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, prefix: str = "") -> None:
        """Raises ValueError naming the offending field."""
        if self.orientation not in HANDLE_ORIENTATIONS:
            raise ValueError(f"{prefix}orientation must be one of {HANDLE_ORIENTATIONS}, "
                             f"got {self.orientation!r}")
        for name in ("length", "depth", "height", "standoff",
                     "mesh_resolution_hint"):
            check_positive(prefix + name, getattr(self, name))
        check_nonnegative(prefix + "mu", self.mu)
        check_nonnegative(prefix + "hunt_crossley_dissipation",
                           self.hunt_crossley_dissipation)
        check_nonnegative(prefix + "relaxation_time", self.relaxation_time)
        if self.standoff <= self.depth / 2:
            raise ValueError(
                f"{prefix}standoff ({self.standoff}) must exceed "
                f"{prefix}depth / 2 ({self.depth / 2}) so the bar clears the "
                "front")


def handle_link_body(hp: HandleParams, indent: str, point_contact_stiffness: float | None = None) -> str:
    """The elements inside the handle's ``<link>`` (its frame: origin at the bar centre, x into the
    object, y along the bar, z the pinch direction): the bar's inertial (the posts neglected), the
    bar and two posts as visuals, and the bar's collision — the only collision geometry an object
    has, rigid hydroelastic with the bar's friction, dissipation and relaxation time.

    ``point_contact_stiffness`` (N/m): the bar's ``drake:point_contact_stiffness``, used only by
    point contacts (a distributed pad's cells); None leaves Drake's default.
    """
    bar = (hp.depth, hp.length, hp.height)
    # Posts: from the bar's back face (x = depth/2) to the front face (x = standoff).
    post_len = hp.standoff - hp.depth / 2
    post_x = (hp.standoff + hp.depth / 2) / 2
    post_y = max(hp.length / 2 - min(POST_INSET, hp.length / 4), 0.0)
    post = (post_len, min(POST_SIDE, hp.length / 4), min(POST_SIDE, hp.height))
    stiffness = ("" if point_contact_stiffness is None else
                 f"{indent}    <drake:point_contact_stiffness>{fmt(point_contact_stiffness)}"
                 "</drake:point_contact_stiffness>\n")
    return (
        inertial_box(HANDLE_MASS, (0, 0, 0), bar, "Handle: solid box of the bar (posts neglected).", indent)
        + box_visual("bar", (0, 0, 0), bar, HANDLE_COLOR, indent)
        + box_visual("post_left", (post_x, post_y, 0), post, HANDLE_COLOR, indent)
        + box_visual("post_right", (post_x, -post_y, 0), post, HANDLE_COLOR, indent)
        + f"{indent}<collision name=\"bar_collision\">\n"
        f"{indent}  <!-- The only collision geometry of the model. -->\n"
        f"{indent}  <pose>0 0 0 0 0 0</pose>\n"
        f"{indent}  <geometry><box><size>{vec(*bar)}</size></box></geometry>\n"
        f"{indent}  <drake:proximity_properties>\n"
        f"{indent}    <drake:rigid_hydroelastic/>\n"
        f"{indent}    <drake:mesh_resolution_hint>{fmt(hp.mesh_resolution_hint)}"
        "</drake:mesh_resolution_hint>\n"
        f"{indent}    <drake:mu_dynamic>{fmt(hp.mu)}</drake:mu_dynamic>\n"
        f"{indent}    <drake:mu_static>{fmt(hp.mu)}</drake:mu_static>\n"
        f"{indent}    <drake:hunt_crossley_dissipation>{fmt(hp.hunt_crossley_dissipation)}"
        "</drake:hunt_crossley_dissipation>\n"
        f"{indent}    <drake:relaxation_time>{fmt(hp.relaxation_time)}</drake:relaxation_time>\n"
        f"{stiffness}"
        f"{indent}  </drake:proximity_properties>\n"
        f"{indent}</collision>\n")
