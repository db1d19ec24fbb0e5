"""The Meshcat replay (``run_episode(html_path=...)``, ``tacman-drake run --html``): what the method
sees, recorded into one animation.

- The camera framed on the gripper and the handle over the task: from the start grasp to where G
  would be at 1.2 × the success progress (:func:`replay_camera`).
- Drake's ``ContactVisualizer``: the hydroelastic contact forces (red) and moments (blue) at each
  contact surface's centroid, 1 cm per 2 N (:func:`add_contact_visualizer`, in the station).
- Both pads' marker fields (:class:`MarkerVisualizer`) as the tracker reports them — the station's
  ``markers_*`` outputs, noise, dropout and latency included — on two panels that float beside
  the gripper facing the camera (:func:`panel_offset`; the true marker field lies between the gel
  and the handle, hidden from every viewpoint): each marker at rest + 5·(p_SM.yz − rest) as in
  the episode plot, drawn ×3, coloured by ΔN = p_SM.x (viridis, 0 → α·e_n, the controller's
  normal bound; grey: missing).
  The left pad's panel is on the screen's left.
- The page titled with the episode: scenario, method, outcome (:func:`replay_html`).

Meshcat records ``SetTransform`` / ``SetProperty`` calls made with a time while it records; the
markers are fixed spheres whose transforms and ``material.color`` are animated.
"""

from __future__ import annotations

import html
import re

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

MARKER_PREFIX = "/tacman/markers"
CONTACT_PREFIX = "contact_forces"
SHEAR_SCALE = 5.0  # as analysis/plot_episode.py's --scale default
PANEL_SCALE = 3.0  # the marker field drawn this many times its size (18 mm → 54 mm)
MARKER_PERIOD = 1.0 / 15  # s between marker keyframes (the sensor runs at 100 Hz)
CAMERA_DISTANCE = 0.3  # m from the start grasp
PANEL_HEIGHT = 0.085  # m from G on the screen, across the gripper's axis
PANEL_SIDE = 0.036  # m from the panels' midpoint to each panel's centre, along the screen's right
PANEL_SHIFT = -0.04  # m from G to the panels' midpoint along the gripper's axis on the screen
PANEL_FORWARD = 0.08  # m from G towards the camera (clear of the object's front)
MISSING_RGB = [0.55, 0.55, 0.55]


def viridis(u: np.ndarray) -> np.ndarray:
    """Matplotlib's viridis colours (n, 3) for u in [0, 1] (clipped), as the episode plot's."""
    from matplotlib import colormaps

    return colormaps["viridis"](np.clip(np.asarray(u, dtype=float), 0.0, 1.0))[..., :3]


def camera_pose(X_WG0: RigidTransform, path_W: np.ndarray | None = None,
                distance: float = CAMERA_DISTANCE) -> tuple[np.ndarray, np.ndarray]:
    """(p_WC, p_WT): a camera looking from behind the gripper (−z_G, the approach reversed), to the
    side along the bar (y_G) and from above (z_W) at the start grasp G0 — or, given the points
    ``path_W`` (k, 3) G passes through, at their middle, backed off by their extent."""
    R = X_WG0.rotation().matrix()
    p = X_WG0.translation()[None, :] if path_W is None else np.vstack([X_WG0.translation(), path_W])
    mid = 0.5 * (p.min(axis=0) + p.max(axis=0))
    extent = float(np.max(np.linalg.norm(p - mid, axis=1)))
    up = np.array([0.0, 0.0, 1.0])
    p_WT = mid + 0.5 * PANEL_HEIGHT * up
    side = R[:, 1] - up * R[2, 1]  # y_G, levelled
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([0.0, -1.0, 0.0])
    back = -R[:, 2] - up * (-R[2, 2])  # −z_G, levelled
    back = back / np.linalg.norm(back) if np.linalg.norm(back) > 1e-6 else np.zeros(3)
    d = 0.3 * back + 0.85 * side + 0.45 * up
    return p_WT + (distance + extent) * d / np.linalg.norm(d), p_WT


def grasp_path(scenario, X_WG0: RigidTransform, n: int = 9) -> np.ndarray:
    """Where G goes if it holds the handle from closed to 1.2 × the success progress (or the end of
    the object's travel): (≤ n, 3), from the object's kinematics (the scenario's geometry: for the
    camera, not for the method)."""
    from tacman_drake.objects import ObjectKinematics

    kin = ObjectKinematics(scenario.object)
    X_WH0 = kin.X_WH(0.0)
    X_HG = X_WH0.inverse() @ X_WG0
    path = []
    for s in np.linspace(0.0, 1.2 * kin.target, n):
        try:
            path.append((kin.X_WH(s) @ X_HG).translation())
        except ValueError:  # past the end of the object's travel (a playboard's groove)
            break
    return np.array(path)


def replay_camera(scenario, X_WG0: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    """(p_WC, p_WT) of the replay's camera: framed on the gripper and handle over the task."""
    return camera_pose(X_WG0, grasp_path(scenario, X_WG0))


def screen_rotation(p_WC: np.ndarray, p_WT: np.ndarray) -> RotationMatrix:
    """R_WD of a panel facing the camera: x_D towards the camera, y_D the screen's right, z_D up."""
    v = (p_WT - p_WC) / np.linalg.norm(p_WT - p_WC)
    right = np.cross(v, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, v)
    return RotationMatrix(np.column_stack([-v, right, up]))


def panel_offset(R_WD: RotationMatrix, approach_W: np.ndarray) -> np.ndarray:
    """From G to the panels' midpoint, in W: ``PANEL_FORWARD`` towards the camera, then on the
    screen ``PANEL_HEIGHT`` (more when sideways) perpendicular to the gripper's axis (its approach
    z_G as seen, at the start), upwards, and ``PANEL_SHIFT`` back along that axis (off the object)."""
    R = R_WD.matrix()
    forward, right, up = R[:, 0], R[:, 1], R[:, 2]
    a = np.array([approach_W @ right, approach_W @ up])
    a = a / np.linalg.norm(a) if np.linalg.norm(a) > 1e-6 else np.array([1.0, 0.0])
    n = np.array([-a[1], a[0]])
    if n[1] < 0 or (abs(n[1]) < 1e-6 and n[0] > 0):
        n = -n  # upwards; sideways: to the left
    height = PANEL_HEIGHT + abs(n[0]) * (PANEL_SIDE + 0.03)
    on_screen = height * n + PANEL_SHIFT * a  # PANEL_SHIFT < 0: back from the object
    return PANEL_FORWARD * forward + on_screen[0] * right + on_screen[1] * up


def add_contact_visualizer(builder, plant, meshcat: Meshcat):
    """Drake's ContactVisualizer on ``plant``'s contact results (recorded with the animation)."""
    from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams

    params = ContactVisualizerParams()
    params.prefix = CONTACT_PREFIX
    params.newtons_per_meter = 200.0  # the 18 N grasp → 9 cm
    params.newton_meters_per_meter = 20.0
    params.radius = 0.0015
    params.publish_period = 1.0 / 32
    return ContactVisualizer.AddToBuilder(builder, plant, meshcat, params)


class MarkerVisualizer(LeafSystem):
    """Both pads' marker fields in Meshcat, as the method reads them, on camera-facing panels.

    .. pydrake_system::

        name: MarkerVisualizer
        input_ports:
        - markers_left
        - markers_right
        - X_WG

    - ``markers_left``, ``markers_right``: the station's outputs of the same names, p_SM (3n).
    - ``X_WG``: the grasp frame's measured pose (the station's ``X_WG_measured``).

    The panels hang at X_WG's origin + :func:`panel_offset` (beside the gripper on the screen, not
    over it), ∓``PANEL_SIDE`` along the screen's right (left pad on the screen's left), with
    rotation R_WD (:func:`screen_rotation`). Marker k sits at
    p_DM = ``PANEL_SCALE``·(0, rest_y + s·(y − rest_y), rest_z + s·(z − rest_z)), s =
    ``shear_scale``, in the colour of ΔN / ``dN_max``; a missing (NaN) marker sits at rest, grey.
    Publishes every ``period`` s and at initialization; while Meshcat records, each publish is a
    keyframe at the context time.
    """

    def __init__(self, meshcat: Meshcat, p_SM_rest: np.ndarray, R_WD: RotationMatrix, *,
                 dN_max: float, shear_scale: float = SHEAR_SCALE, period: float = MARKER_PERIOD,
                 approach_W=(1.0, 0.0, 0.0), prefix: str = MARKER_PREFIX):
        super().__init__()
        self._offset = panel_offset(R_WD, np.asarray(approach_W, dtype=float))
        if not dN_max > 0:
            raise ValueError(f"dN_max must be > 0 m, got {dN_max}")
        self._meshcat = meshcat
        self._rest = np.asarray(p_SM_rest, dtype=float).reshape(-1, 3)
        self._n = len(self._rest)
        self._R_WD = R_WD
        self._dN_max = float(dN_max)
        self._s = float(shear_scale)
        self._prefix = prefix
        self._paths = {side: [f"{prefix}/{side}/m{k}" for k in range(self._n)] for side in ("left", "right")}
        self._ports = [self.DeclareVectorInputPort(f"markers_{side}", 3 * self._n)
                       for side in ("left", "right")]
        self._X_WG_port = self.DeclareAbstractInputPort("X_WG", AbstractValue.Make(RigidTransform()))
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._initialize)
        pitch = (np.min(np.linalg.norm(self._rest[1:, 1:] - self._rest[0, 1:], axis=1)) if self._n > 1
                 else 3e-3)
        self._radius = 0.28 * pitch * PANEL_SCALE
        span = np.ptp(self._rest[:, 1:], axis=0) * PANEL_SCALE + 4 * self._radius
        self._plate = Box(0.001, float(span[0]), float(span[1]))

    def _panel_poses(self, X_WG: RigidTransform) -> dict:
        right = self._R_WD.matrix()[:, 1]
        p0 = X_WG.translation() + self._offset
        return {side: RigidTransform(self._R_WD, p0 + sign * PANEL_SIDE * right)
                for side, sign in (("left", -1.0), ("right", 1.0))}

    def _initialize(self, context):
        m = self._meshcat
        for side in ("left", "right"):
            m.SetObject(f"{self._prefix}/{side}/plate", self._plate, Rgba(0.15, 0.15, 0.18, 0.85))
            m.SetTransform(f"{self._prefix}/{side}/plate", RigidTransform([-2 * self._radius, 0, 0]))
            for path in self._paths[side]:
                m.SetObject(path, Sphere(self._radius), Rgba(*MISSING_RGB, 1.0))
        self._publish(context)

    def _publish(self, context):
        t = context.get_time()
        m = self._meshcat
        panels = self._panel_poses(self._X_WG_port.Eval(context))
        for side, port in zip(("left", "right"), self._ports):
            m.SetTransform(f"{self._prefix}/{side}", panels[side], t)
            p = port.Eval(context).reshape(-1, 3)
            ok = np.all(np.isfinite(p), axis=1)
            yz = np.where(ok[:, None], self._rest[:, 1:] + self._s * (p[:, 1:] - self._rest[:, 1:]),
                          self._rest[:, 1:]) * PANEL_SCALE
            rgb = viridis(np.where(ok, p[:, 0], 0.0) / self._dN_max)
            rgb[~ok] = MISSING_RGB
            for k, path in enumerate(self._paths[side]):
                m.SetTransform(path, RigidTransform([0.0, yz[k, 0], yz[k, 1]]), t)
                m.SetProperty(path + "/<object>", "material.color", rgb[k].tolist(), t)


def add_replay_visualizers(builder, station, scenario, info, meshcat: Meshcat) -> MarkerVisualizer:
    """Frames the camera (:func:`replay_camera`) and adds a :class:`MarkerVisualizer` on ``station``'s
    ``markers_*`` and ``X_WG_measured`` outputs (the station draws the bodies and contact forces)."""
    camera = replay_camera(scenario, info.X_WG0)
    meshcat.SetCameraPose(*camera)
    p = scenario.controller
    viz = builder.AddNamedSystem("marker_visualizer", MarkerVisualizer(
        meshcat, scenario.gel.marker_positions(), screen_rotation(*camera),
        dN_max=p.alpha * p.e_n, period=max(scenario.sensor.period, MARKER_PERIOD),
        approach_W=info.X_WG0.rotation().matrix()[:, 2]))
    for side in ("left", "right"):
        builder.Connect(station.GetOutputPort(f"markers_{side}"), viz.GetInputPort(f"markers_{side}"))
    builder.Connect(station.GetOutputPort("X_WG_measured"), viz.GetInputPort("X_WG"))
    return viz


def replay_title(record: dict) -> str:
    """The page title: scenario, method, outcome (termination, progress / target)."""
    outcome = "success" if record.get("success") else record.get("termination", "?")
    q, target, unit = record.get("progress"), record.get("target"), record.get("unit", "")
    prog = f", progress {q:g} / {target:g} {unit}" if q is not None and target is not None else ""
    return (f"tacman-drake: {record.get('scenario')} · {record.get('method')} · seed {record.get('seed')}"
            f" · {outcome}{prog} · {record.get('sim_time_s')} s")


def replay_html(meshcat: Meshcat, record: dict) -> str:
    """Meshcat's self-contained page of the recording, titled with the episode."""
    page = meshcat.StaticHtml()
    title = f"<title>{html.escape(replay_title(record))}</title>"
    page, n = re.subn(r"<title>.*?</title>", lambda _: title, page, count=1, flags=re.DOTALL)
    if n == 0:
        page = page.replace("<head>", "<head>\n" + title, 1)
    return page
