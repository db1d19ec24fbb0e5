"""Tests for models/gen3/gen3.sdf (Kinova-Gen3-class 7-DoF arm, primitives).

The expected kinematics are typed in here again from the public Kinova Gen3
joint-origin table (see models/gen3/README.md) and composed by hand with
numpy, so they are an independent check of the SDF, not a re-read of it.
"""

from pathlib import Path

import numpy as np
import pytest

from pydrake.geometry import Role
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    DiscreteContactApproximation,
    MultibodyPlantConfig,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

SDF_PATH = Path(__file__).resolve().parents[1] / "models" / "gen3" / "gen3.sdf"

LINKS = [
    "base_link",
    "shoulder_link",
    "half_arm_1_link",
    "half_arm_2_link",
    "forearm_link",
    "spherical_wrist_1_link",
    "spherical_wrist_2_link",
    "bracelet_link",
]
JOINTS = [f"joint_{i}" for i in range(1, 8)]

PI = np.pi
# (xyz [m], roll [rad]) of joint_i's frame in its parent link frame; pitch and
# yaw are zero for every row of the public table.
JOINT_ORIGINS = [
    ((0.0, 0.0, 0.15643), PI),
    ((0.0, 0.005375, -0.12838), PI / 2),
    ((0.0, -0.21038, -0.006375), -PI / 2),
    ((0.0, 0.006375, -0.21038), PI / 2),
    ((0.0, -0.20843, -0.006375), -PI / 2),
    ((0.0, 0.00017505, -0.10593), PI / 2),
    ((0.0, -0.10593, -0.00017505), -PI / 2),
]
TOOL_ORIGIN = ((0.0, 0.0, -0.061525), PI)  # relative to bracelet_link

MASSES = [1.697, 1.3773, 1.1636, 1.1636, 0.9302, 0.6781, 0.6781, 0.5006]
POSITION_LIMITS = [6.28, 2.41, 6.28, 2.66, 6.28, 2.23, 6.28]
EFFORT_LIMITS = [39.0, 39.0, 39.0, 39.0, 9.0, 9.0, 9.0]
VELOCITY_LIMITS = [0.87, 0.87, 0.87, 0.87, 1.2, 1.2, 1.2]
# (Kp [N·m/rad], Kd [N·m·s/rad]) as documented in models/gen3/README.md.
GAINS = [
    (20000.0, 145.0),
    (20000.0, 212.0),
    (20000.0, 112.0),
    (20000.0, 134.0),
    (5000.0, 13.4),
    (5000.0, 15.7),
    (5000.0, 2.68),
]

Q_TEST = np.array([0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1])


def _make_plant(weld_base=False):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=0.002, discrete_contact_approximation="sap"
        ),
        builder,
    )
    parser = Parser(plant)
    parser.SetStrictParsing()  # any parser warning becomes an error
    (instance,) = parser.AddModels(str(SDF_PATH))
    if weld_base:
        plant.WeldFrames(
            plant.world_frame(), plant.GetFrameByName("base_link", instance)
        )
    plant.Finalize()
    return builder, plant, scene_graph, instance


# --- independent hand composition -------------------------------------------


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _homog(R, p):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _hand_fk_tool(q):
    """4x4 pose of tool_frame in base_link, composed from the table."""
    T = np.eye(4)
    for (xyz, roll), qi in zip(JOINT_ORIGINS, q):
        T = T @ _homog(_rot_x(roll), xyz) @ _homog(_rot_z(qi), np.zeros(3))
    xyz, roll = TOOL_ORIGIN
    return T @ _homog(_rot_x(roll), xyz)


def _drake_fk_tool(plant, instance, q):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, instance, q)
    X = plant.GetFrameByName("tool_frame", instance).CalcPose(
        context, plant.GetFrameByName("base_link", instance)
    )
    return X.GetAsMatrix4()


# --- tests ------------------------------------------------------------------


def test_parses_with_seven_revolute_joints_and_pd_actuators():
    _, plant, scene_graph, instance = _make_plant()
    assert plant.time_step() == pytest.approx(0.002)
    assert (
        plant.get_discrete_contact_approximation()
        == DiscreteContactApproximation.kSap
    )

    assert plant.GetModelInstanceName(instance) == "gen3"
    body_names = [plant.get_body(b).name() for b in plant.GetBodyIndices(instance)]
    assert body_names == LINKS

    # Unwelded, Finalize() adds one ephemeral floating joint for base_link;
    # every joint that comes from the SDF must be one of our 7 revolutes.
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
    sdf_joints = [j for j in joints if not j.is_ephemeral()]
    assert sorted(j.name() for j in sdf_joints) == JOINTS
    assert all(j.type_name() == "revolute" for j in sdf_joints)
    floating = [j for j in joints if j.is_ephemeral()]
    assert len(floating) == 1 and floating[0].child_body().name() == "base_link"
    for j, name in enumerate(JOINTS):
        joint = plant.GetJointByName(name, instance)
        assert joint.type_name() == "revolute"
        assert joint.parent_body().name() == LINKS[j]
        assert joint.child_body().name() == LINKS[j + 1]
        np.testing.assert_array_equal(joint.revolute_axis(), [0.0, 0.0, 1.0])
        # Joint frame on the child coincides with the child link frame
        # (Drake still creates a separate `<joint>_child` frame for it).
        X_CJc = joint.frame_on_child().GetFixedPoseInBodyFrame()
        np.testing.assert_allclose(X_CJc.GetAsMatrix4(), np.eye(4), atol=1e-15)
        lim = POSITION_LIMITS[j]
        np.testing.assert_allclose(joint.position_lower_limits(), [-lim])
        np.testing.assert_allclose(joint.position_upper_limits(), [lim])
        np.testing.assert_allclose(
            joint.velocity_upper_limits(), [VELOCITY_LIMITS[j]]
        )
        assert joint.default_damping() == pytest.approx(0.1)

    actuator_indices = plant.GetJointActuatorIndices(instance)
    assert len(actuator_indices) == 7
    assert plant.num_actuated_dofs(instance) == 7
    for j, name in enumerate(JOINTS):
        actuator = plant.GetJointActuatorByName(name, instance)
        assert actuator.joint().name() == name
        assert actuator.effort_limit() == pytest.approx(EFFORT_LIMITS[j])
        # pydrake spells C++ has_controller_gains() as has_controller().
        assert actuator.has_controller()
        gains = actuator.get_controller_gains()
        assert (gains.p, gains.d) == pytest.approx(GAINS[j])

    # The arm must not collide with anything: no proximity geometry at all,
    # but it does have (illustration) visuals.
    inspector = scene_graph.model_inspector()
    assert inspector.NumGeometriesWithRole(Role.kProximity) == 0
    assert inspector.NumGeometriesWithRole(Role.kIllustration) > 0

    # The base is free in the SDF (the station welds it): 7 floating-base
    # positions (quaternion + xyz) plus the 7 arm joints.
    assert plant.num_positions(instance) == 7 + 7
    assert plant.num_velocities(instance) == 6 + 7


def test_tool_frame_fk_at_zero_matches_hand_composition():
    _, plant, _, instance = _make_plant(weld_base=True)
    q = np.zeros(7)
    X_drake = _drake_fk_tool(plant, instance, q)
    X_hand = _hand_fk_tool(q)
    np.testing.assert_allclose(X_drake, X_hand, atol=1e-9, rtol=0)

    # At q = 0 the arm points straight up: the tool is at
    # z = sum of the vertical offsets, y = -(sum of the small lateral offsets),
    # and the rolls sum to 2*pi so the orientation is the identity.
    z = 0.15643 + 0.12838 + 0.21038 + 0.21038 + 0.20843 + 0.10593 + 0.10593 + 0.061525
    y = -(0.005375 + 3 * 0.006375 + 2 * 0.00017505)
    np.testing.assert_allclose(X_drake[:3, 3], [0.0, y, z], atol=1e-9, rtol=0)
    np.testing.assert_allclose(X_drake[:3, :3], np.eye(3), atol=1e-9, rtol=0)


def test_tool_frame_fk_at_nonzero_q_matches_hand_composition():
    _, plant, _, instance = _make_plant(weld_base=True)
    X_drake = _drake_fk_tool(plant, instance, Q_TEST)
    X_hand = _hand_fk_tool(Q_TEST)
    np.testing.assert_allclose(X_drake, X_hand, atol=1e-9, rtol=0)
    # Guard against a vacuous comparison: the pose really moved.
    assert np.linalg.norm(X_hand[:3, 3] - _hand_fk_tool(np.zeros(7))[:3, 3]) > 0.1


def test_total_mass_is_sum_of_link_masses():
    _, plant, _, instance = _make_plant(weld_base=True)
    context = plant.CreateDefaultContext()
    expected = sum(MASSES)
    assert expected == pytest.approx(8.1885, abs=1e-12)
    assert plant.CalcTotalMass(context, [instance]) == pytest.approx(
        expected, abs=1e-9
    )
    for name, m in zip(LINKS, MASSES):
        assert plant.GetBodyByName(name, instance).default_mass() == pytest.approx(m)


def test_pd_holds_pose_without_gravity_compensation():
    builder, plant, _, instance = _make_plant(weld_base=True)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)

    q0 = Q_TEST.copy()
    plant.SetPositions(plant_context, instance, q0)
    plant.SetVelocities(plant_context, instance, np.zeros(7))
    plant.get_desired_state_input_port(instance).FixValue(
        plant_context, np.concatenate([q0, np.zeros(7)])
    )
    # Gravity (default -9.81 z) acts and there is no feed-forward term: the
    # actuation input port is left disconnected (zero), so only the implicit
    # PD holds the arm. Sanity: gravity really loads the arm at q0.
    tau_g = plant.CalcGravityGeneralizedForces(plant_context)
    assert np.max(np.abs(tau_g)) > 1.0

    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.5)

    q = plant.GetPositions(plant_context, instance)
    v = plant.GetVelocities(plant_context, instance)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    assert np.max(np.abs(q - q0)) < 0.1
    # Settled by 0.5 s (gains are near-critically damped).
    assert np.max(np.abs(v)) < 0.01
