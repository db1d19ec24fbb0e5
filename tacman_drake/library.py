"""The named object library: everyday families, Bézier playboards and the evaluation suites.

PartNet-Mobility (the paper's 25 + 25 everyday objects) cannot be fetched offline, so two
procedural families stand in for it, deterministic by index:

``prismatic_{k}``
    Drawers: front 0.30–0.60 × 0.15–0.35 m at 0.25–0.50 m height, a bar 60–160 mm long
    (14–20 mm deep, 12–25 mm high, 30–60 mm standoff), horizontal or (30 %) vertical, anywhere
    on the front; 1–4 kg, joint damping 1–8 N·s/m, bar friction μ 0.6–1.0, travel 0.30–0.45 m.
``revolute_{k}``
    Doors hinged left or right, optionally (50 %) with the hinge up to 40 mm in from the edge;
    front 0.30–0.55 × 0.30–0.60 m; the bar (horizontal or 50 % vertical) between the centre and
    the free edge; 1–3 kg, damping 0.1–1.0 N·m·s/rad, μ 0.6–1.0.

Bar depth is kept ≥ 14 mm: at the default 16 N grasp a thinner bar presses the gel past the
α·e_n bound before the first pull (the grasp-force study, docs/figures/grasp_force.md).
Joint Coulomb friction is not varied: Drake's SDFormat parser has no joint friction.

``pb{order}_{seed}``
    Bézier playboards of order 2–5 (Appendix C), :mod:`tacman_drake.objects.playboard`. The arm
    base stands at the world origin for them and grasps the train's bar from above.

Every generated drawer and door is checked to be reachable: the arm's inverse kinematics must
find the grasp along the object's true path from closed to 1.1× its success threshold; a
candidate that fails is redrawn (the next draw of the same index's generator), so
``prismatic_7`` is always the same object. A playboard is fixed by its seed (no redraw); the
same check along its groove to the far end (:func:`reachable`, ``tacman-drake scenarios
--check-reach paper``) passes for all 100 of the ``paper`` suite. The suites:

``paper``: ``prismatic_0..24``, ``revolute_0..24``, ``pb{2,3,4,5}_0..24`` (150 objects).
``smoke``: one of each category (6 objects), for CI.
"""

import copy
import dataclasses
import functools
import math
import re

import numpy as np

from tacman_drake.categories import CATEGORIES, FAMILY_SIZE, PLAYBOARD_ORDERS  # noqa: F401 (re-exported)
from tacman_drake.objects.params import HandleParams, ObjectParams
from tacman_drake.objects.kinematics import ObjectKinematics
from tacman_drake.objects.playboard import PlayboardParams
from tacman_drake.objects.playboard_model import Playboard
from tacman_drake.priors import PAPER_XI_STD
from tacman_drake.scenario import Scenario
from tacman_drake.arm import initial_grasp_pose, make_arm_control_plant, solve_arm_ik

_NAME = re.compile(r"^(?:(prismatic|revolute)_(0|[1-9]\d*)|pb([2-5])_(0|[1-9]\d*))$")  # no "07"
_FAMILY_SEED = 20240613  # fixes the families; changing it changes every generated object
_MAX_DRAWS = 50

#: Simulated-time caps [s] (the evaluator's, not the method's): Tac-Man opens a door 60° in
#: ≈ 25–60 s and a drawer 0.25 m in ≈ 15 s; it follows a groove at ≈ 7–9 mm/s, so a playboard
#: gets PLAYBOARD_TIME_BASE + PLAYBOARD_TIME_PER_M × d_E.
FAMILY_SIMULATION_TIME = {"prismatic": 60.0, "revolute": 120.0}
PLAYBOARD_TIME_BASE = 30.0
PLAYBOARD_TIME_PER_M = 150.0

#: Arm placement and posture for the playboards: base at the origin looking along +x, a
#: top-down grasp (G z = −z world) over the board.
PLAYBOARD_ARM_BASE = [0.0, 0.0, 0.0]
PLAYBOARD_Q_NOMINAL = [0.0, 0.35, math.pi, -2.0, 0.0, -0.75, math.pi / 2]


def is_library_name(name: str) -> bool:
    return _NAME.match(str(name)) is not None


def category(name: str) -> str:
    """"prismatic", "revolute", "PB-2" … "PB-5" for library names, "other" otherwise."""
    m = _NAME.match(str(name))
    if m is None:
        return "other"
    return m.group(1) if m.group(1) else f"PB-{m.group(3)}"


def suite_names(suite: str) -> list:
    """Scenario names of an evaluation suite ("paper" or "smoke")."""
    if suite == "paper":
        names = [f"prismatic_{k}" for k in range(FAMILY_SIZE)]
        names += [f"revolute_{k}" for k in range(FAMILY_SIZE)]
        names += [f"pb{n}_{k}" for n in PLAYBOARD_ORDERS for k in range(FAMILY_SIZE)]
        return names
    if suite == "smoke":
        return ["prismatic_0", "revolute_0"] + [f"pb{n}_0" for n in PLAYBOARD_ORDERS]
    raise ValueError(f"unknown suite {suite!r}; choose from paper, smoke")


def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


def _draw_handle(rng, vertical: bool):
    """A bar of the families' ranges; returns it and its extent along world y and z [m]."""
    handle = HandleParams(length=_u(rng, 0.06, 0.16), depth=_u(rng, 0.014, 0.020),
                          height=_u(rng, 0.012, 0.025), standoff=_u(rng, 0.03, 0.06),
                          mu=_u(rng, 0.6, 1.0),
                          orientation="vertical" if vertical else "horizontal")
    if vertical:
        return handle, handle.height, handle.length
    return handle, handle.length, handle.height


def _draw_prismatic(rng) -> ObjectParams:
    w, h = _u(rng, 0.30, 0.60), _u(rng, 0.15, 0.35)
    handle, along_y, along_z = _draw_handle(rng, vertical=rng.uniform() < 0.3)
    if along_z > h - 0.04:  # a vertical bar taller than the front: shorten it
        handle.length = h - 0.04
        along_z = handle.length
    depth = _u(rng, 0.35, 0.50)
    return ObjectParams(
        kind="drawer", front_width=w, front_height=h, x_front=_u(rng, 0.70, 0.80),
        y_center=_u(rng, -0.05, 0.15), z_center=_u(rng, 0.25, 0.50), carcass_depth=depth,
        travel=min(depth - 0.04, 0.45), moving_mass=_u(rng, 1.0, 4.0),
        joint_damping=_u(rng, 1.0, 8.0), handle=handle,
        handle_offset=[_u(rng, -1, 1) * (w / 2 - along_y / 2 - 0.02),
                       _u(rng, -1, 1) * (h / 2 - along_z / 2 - 0.02)])


def _draw_revolute(rng) -> ObjectParams:
    left = rng.uniform() < 0.5
    w, h = _u(rng, 0.30, 0.55), _u(rng, 0.30, 0.60)
    handle, along_y, along_z = _draw_handle(rng, vertical=rng.uniform() < 0.5)
    inset = _u(rng, 0.0, 0.04) if rng.uniform() < 0.5 else 0.0
    free = -1.0 if left else 1.0  # the free edge is opposite the hinge
    reach = w / 2 - along_y / 2 - 0.02
    return ObjectParams(
        kind="cabinet_left" if left else "cabinet_right", front_width=w, front_height=h,
        x_front=_u(rng, 0.72, 0.80), y_center=_u(rng, -0.05, 0.20),
        z_center=max(_u(rng, 0.25, 0.50), h / 2 + 0.02), carcass_depth=_u(rng, 0.30, 0.45),
        moving_mass=_u(rng, 1.0, 3.0), joint_damping=_u(rng, 0.1, 1.0), hinge_inset=inset,
        handle=handle,
        handle_offset=[free * _u(rng, 0.0, 1.0) * reach,
                       _u(rng, -1, 1) * (h / 2 - along_z / 2 - 0.02)])


def reachable(scenario) -> bool:
    """True if the arm's IK reaches the grasp along the object's true path: to 1.1× the target
    for a drawer or door, to the groove's far end (the target) for a playboard."""
    return _reachable(scenario)


def _reachable(scenario) -> bool:
    """True if the arm's IK reaches the grasp along the object's true path to 1.1× target."""

    kin = ObjectKinematics(scenario.object)
    plant = make_arm_control_plant(scenario)
    X_WG0 = initial_grasp_pose(scenario)
    X_HG = kin.X_WH(0.0).inverse() @ X_WG0
    if scenario.object.kind == "playboard":  # the groove ends at the target
        s_max = kin.target
    else:
        s_max = min(1.1 * kin.target, scenario.object.joint_upper_limit)
    q = np.asarray(scenario.arm.q_nominal, dtype=float)
    for s in np.linspace(0.0, s_max, 7):
        try:
            q = solve_arm_ik(plant, kin.X_WH(s) @ X_HG, q)
        except ValueError:
            return False
    return True


@functools.lru_cache(maxsize=None)
def _family_object(family: str, k: int) -> ObjectParams:

    rng = np.random.default_rng([_FAMILY_SEED, 0 if family == "prismatic" else 1, k])
    draw = _draw_prismatic if family == "prismatic" else _draw_revolute
    for _ in range(_MAX_DRAWS):
        params = draw(rng)
        if _reachable(Scenario(name=f"{family}_{k}", object=params)):
            return params
    raise RuntimeError(f"no reachable {family} object in {_MAX_DRAWS} draws for index {k}")


def make_scenario(name: str, base=None):
    """The Scenario of a library object (``prismatic_{k}``, ``revolute_{k}``,
    ``pb{order}_{seed}``), on top of ``base`` (default: ``Scenario()``; shallow: it shares
    ``base``'s blocks). The generator behind :func:`tacman_drake.catalog.load_scenario`, the one
    way in (which copies its ``defaults`` first, validates, and lays overlays on top).
    ValueError for a name that is not a library object's."""

    m = _NAME.match(str(name))
    if m is None:
        raise ValueError(f"not a library object name: {name!r} (prismatic_K, revolute_K, "
                         "pb{2..5}_SEED)")
    base = Scenario() if base is None else base
    # §V-B: the pre-planned baseline's model carries ξ ~ N(0, 0.01) on these objects.
    base = dataclasses.replace(base, run=dataclasses.replace(base.run, prior_xi_std=PAPER_XI_STD))
    if m.group(1):
        family, k = m.group(1), int(m.group(2))
        if k >= FAMILY_SIZE * 40:
            raise ValueError(f"{name}: index too large")
        params = copy.deepcopy(_family_object(family, k))  # never hand out the cached object
        T = FAMILY_SIMULATION_TIME[family]
        return dataclasses.replace(base, name=name, object=params,
                                   run=dataclasses.replace(base.run, simulation_time=T))
    return _playboard_scenario(name, int(m.group(3)), int(m.group(4)), base)


def _playboard_scenario(name: str, order: int, seed: int, base):

    board = PlayboardParams(order=order, seed=seed)
    params = ObjectParams(kind="playboard", handle=dataclasses.replace(base.object.handle),
                          playboard=board)
    arm = dataclasses.replace(base.arm, base_xyz=list(PLAYBOARD_ARM_BASE), base_yaw=0.0,
                              q_nominal=list(PLAYBOARD_Q_NOMINAL))
    # The handle frame's y is the curve's tangent at the start; G y = −H y for the grasp
    # R_HG = R_WG_FRONTAL, so "pull forwards along the bar" is −y in G.
    controller = dataclasses.replace(base.controller, direction_G=[0.0, -1.0, 0.0])

    d_E = Playboard(params.resolved_playboard).target
    run = dataclasses.replace(base.run, simulation_time=round(
        PLAYBOARD_TIME_BASE + PLAYBOARD_TIME_PER_M * d_E))
    return dataclasses.replace(base, name=name, object=params, arm=arm, controller=controller,
                               run=run)
