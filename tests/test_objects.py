"""Tests for tacman_drake.objects (procedural articulated-object SDFs).

Run: make test   (or: .venv/bin/python -m pytest \
    tests/test_objects.py -q)
"""

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Role, SceneGraph, TriangleSurfaceMesh
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tacman_drake.objects import (
    FRONT_KINDS,
    OBJECT_KINDS,
    HandleParams,
    ObjectParams,
    make_object_sdf,
)
from tacman_drake.objects.articulated import DEFAULT_SDF_KINDS
from tacman_drake.objects.params import joint_name, joint_type, moving_link_name, success_threshold

MODELS_DIR = Path(__file__).resolve().parents[1] / "models" / "objects"


def _build(sdf: str):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=0.002,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    (model,) = Parser(plant).AddModelsFromString(sdf, "sdf")
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, model


def _non_weld_joints(plant: MultibodyPlant):
    joints = [plant.get_joint(i) for i in plant.GetJointIndices()]
    return [j for j in joints if j.type_name() != "weld"]


def _handle_in_world(plant, context) -> np.ndarray:
    return plant.GetFrameByName("handle_frame").CalcPoseInWorld(
        context).translation()


def _rot(axis, angle) -> np.ndarray:
    """Rodrigues rotation matrix about a unit axis."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


@pytest.fixture(params=FRONT_KINDS)
def kind(request):
    return request.param


def test_kind_helpers():
    assert FRONT_KINDS == (
        "drawer", "cabinet_left", "cabinet_right", "cabinet_bottom")
    assert OBJECT_KINDS[:4] == FRONT_KINDS
    assert joint_type("drawer") == "prismatic"
    assert joint_name("drawer") == "drawer_joint"
    assert moving_link_name("drawer") == "drawer"
    assert success_threshold("drawer") == pytest.approx(0.25)
    for k in FRONT_KINDS[1:]:
        assert joint_type(k) == "revolute"
        assert joint_name(k) == "door_joint"
        assert moving_link_name(k) == "door"
        assert success_threshold(k) == pytest.approx(math.radians(60))
    with pytest.raises(ValueError, match="kind"):
        joint_type("fridge")


def test_kind_defaults():
    drawer = ObjectParams(kind="drawer")
    door = ObjectParams(kind="cabinet_left")
    assert drawer.resolved_moving_mass == 2.0
    assert door.resolved_moving_mass == 1.5
    assert drawer.resolved_joint_damping == 2.0
    assert door.resolved_joint_damping == 0.2
    assert ObjectParams(kind="drawer", moving_mass=3.0).resolved_moving_mass \
        == 3.0


def test_plant_structure(kind):
    p = ObjectParams(kind=kind)
    diagram, plant, scene_graph, model = _build(make_object_sdf(p))
    assert plant.GetModelInstanceName(model) == kind
    assert plant.num_actuators() == 0
    for body in ("carcass", moving_link_name(kind), "handle"):
        plant.GetBodyByName(body, model)

    joints = _non_weld_joints(plant)
    assert len(joints) == 1
    (joint,) = joints
    assert joint.name() == joint_name(kind)
    expected_cls = PrismaticJoint if kind == "drawer" else RevoluteJoint
    assert isinstance(joint, expected_cls)
    assert joint.type_name() == joint_type(kind)
    upper = p.travel if kind == "drawer" else p.max_angle
    np.testing.assert_allclose(joint.position_lower_limits(), [0.0])
    np.testing.assert_allclose(joint.position_upper_limits(), [upper])
    np.testing.assert_allclose(joint.default_damping(),
                               p.resolved_joint_damping)
    # The carcass is welded to the world by the SDF itself.
    carcass = plant.GetBodyByName("carcass", model)
    assert plant.GetJointByName("carcass_weld", model).parent_body().index() \
        == plant.world_body().index()
    assert plant.GetJointByName("carcass_weld", model).child_body().index() \
        == carcass.index()

    moving = plant.GetBodyByName(moving_link_name(kind), model)
    assert moving.default_mass() == pytest.approx(p.resolved_moving_mass)
    assert plant.GetBodyByName("handle", model).default_mass() == \
        pytest.approx(0.05)


def test_only_handle_collides_and_is_rigid_hydroelastic(kind):
    p = ObjectParams(kind=kind)
    diagram, plant, scene_graph, model = _build(make_object_sdf(p))
    inspector = scene_graph.model_inspector()
    proximity = inspector.GetAllGeometryIds(Role.kProximity)
    assert len(proximity) == 1
    (gid,) = proximity
    handle = plant.GetBodyByName("handle", model)
    assert plant.GetBodyFromFrameId(inspector.GetFrameId(gid)).index() == \
        handle.index()

    props = inspector.GetProximityProperties(gid)
    # compliance_type is a C++-internal enum that pydrake cannot unpack; its
    # presence plus the rigid (surface-mesh) representation built by
    # SceneGraph identify a rigid hydroelastic geometry. A compliant one
    # would carry hydroelastic_modulus and a VolumeMesh.
    assert props.HasProperty("hydroelastic", "compliance_type")
    assert not props.HasProperty("hydroelastic", "hydroelastic_modulus")
    assert isinstance(inspector.maybe_get_hydroelastic_mesh(gid),
                      TriangleSurfaceMesh)
    assert props.GetProperty("hydroelastic", "resolution_hint") == \
        pytest.approx(p.handle.mesh_resolution_hint)
    friction = props.GetProperty("material", "coulomb_friction")
    assert friction.static_friction() == pytest.approx(p.handle.mu)
    assert friction.dynamic_friction() == pytest.approx(p.handle.mu)
    assert props.GetProperty("material", "hunt_crossley_dissipation") == \
        pytest.approx(p.handle.hunt_crossley_dissipation)
    shape = inspector.GetShape(gid)
    np.testing.assert_allclose(
        [shape.width(), shape.depth(), shape.height()],
        [p.handle.depth, p.handle.length, p.handle.height])


def test_handle_makes_hydroelastic_contact_with_compliant_pad():
    """End to end: a compliant pad pressed on the bar gives a hydroelastic
    contact surface (not a point-contact fallback)."""
    from pydrake.geometry import (
        AddCompliantHydroelasticProperties, Box, ProximityProperties)
    from pydrake.math import RigidTransform

    p = ObjectParams(kind="drawer")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.002,
                             discrete_contact_approximation="sap",
                             contact_model="hydroelastic_with_fallback",
                             # Sampled ports (the default) report nothing
                             # before the first step; compute on demand.
                             use_sampled_output_ports=False),
        builder)
    Parser(plant).AddModelsFromString(make_object_sdf(p), "sdf")
    props = ProximityProperties()
    AddCompliantHydroelasticProperties(
        resolution_hint=0.005, hydroelastic_modulus=1e6, properties=props)
    # A 2 cm pad whose bottom face dips 1 mm into the bar's top face.
    z_pad = p.z_center + p.handle.height / 2 + 0.01 - 0.001
    plant.RegisterCollisionGeometry(
        plant.world_body(),
        RigidTransform([p.x_front - p.handle.standoff, p.y_center, z_pad]),
        Box(0.02, 0.02, 0.02), "pad", props)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    results = plant.get_contact_results_output_port().Eval(
        plant.GetMyContextFromRoot(context))
    assert results.num_hydroelastic_contacts() == 1
    assert results.num_point_pair_contacts() == 0


def test_handle_at_closed_state(kind):
    p = ObjectParams(kind=kind, y_center=0.1, z_center=0.42)
    diagram, plant, _, _ = _build(make_object_sdf(p))
    context = plant.CreateDefaultContext()
    expected = [p.x_front - p.handle.standoff, p.y_center, p.z_center]
    np.testing.assert_allclose(_handle_in_world(plant, context), expected,
                               rtol=0, atol=1e-9)
    # handle_frame and the handle link frame coincide, parallel to world.
    X_WH = plant.GetBodyByName("handle").EvalPoseInWorld(context)
    np.testing.assert_allclose(X_WH.translation(), expected, atol=1e-9)
    np.testing.assert_allclose(X_WH.rotation().matrix(), np.eye(3),
                               atol=1e-12)


def test_drawer_opening_moves_handle_towards_robot():
    p = ObjectParams(kind="drawer")
    diagram, plant, _, _ = _build(make_object_sdf(p))
    context = plant.CreateDefaultContext()
    plant.GetJointByName("drawer_joint").set_translation(context, 0.3)
    np.testing.assert_allclose(
        _handle_in_world(plant, context),
        [p.x_front - p.handle.standoff - 0.3, p.y_center, p.z_center],
        rtol=0, atol=1e-9)


def test_cabinet_left_at_90_degrees():
    p = ObjectParams(kind="cabinet_left", y_center=0.05)
    diagram, plant, _, _ = _build(make_object_sdf(p))
    context = plant.CreateDefaultContext()
    plant.GetJointByName("door_joint").set_angle(context, math.pi / 2)
    # Hinge on the +y edge in the outer face plane: (x_front, y_c + w/2).
    # The handle sits (-standoff, -w/2) from it; opening by 90 deg swings it
    # to (-w/2, +standoff) from the hinge: out towards the robot, on the
    # left (+y) side.
    w, s = p.front_width, p.handle.standoff
    expected = [p.x_front - w / 2, p.y_center + w / 2 + s, p.z_center]
    np.testing.assert_allclose(_handle_in_world(plant, context), expected,
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind_, hinge_offset, axis", [
    ("cabinet_left", (0.0, +0.5, 0.0), (0, 0, -1)),
    ("cabinet_right", (0.0, -0.5, 0.0), (0, 0, +1)),
    ("cabinet_bottom", (0.0, 0.0, -0.5), (0, -1, 0)),
])
@pytest.mark.parametrize("angle", [0.3, math.pi / 2, 1.9])
def test_door_kinematics_and_opening_direction(kind_, hinge_offset, axis,
                                               angle):
    p = ObjectParams(kind=kind_)
    diagram, plant, _, _ = _build(make_object_sdf(p))
    context = plant.CreateDefaultContext()
    plant.GetJointByName("door_joint").set_angle(context, angle)
    scale = np.array([0.0, p.front_width, p.front_height])
    hinge = np.array([p.x_front, p.y_center, p.z_center]) + \
        scale * np.array(hinge_offset)
    handle0 = np.array([p.x_front - p.handle.standoff, p.y_center,
                        p.z_center])
    expected = hinge + _rot(axis, angle) @ (handle0 - hinge)
    actual = _handle_in_world(plant, context)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-9)
    # Opening always brings the handle towards the robot (-x).
    assert actual[0] < handle0[0]


def test_sdf_text_mentions_expected_names(kind):
    sdf = make_object_sdf(ObjectParams(kind=kind))
    assert f'<model name="{kind}">' in sdf
    assert '<frame name="handle_frame" attached_to="handle">' in sdf
    assert sdf.count("<collision") == 1
    assert "<drake:rigid_hydroelastic/>" in sdf


def test_simulation_at_rest_stays_closed(kind):
    p = ObjectParams(kind=kind)
    diagram, plant, _, _ = _build(make_object_sdf(p))
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.2)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    q = plant.GetPositions(plant_context)
    v = plant.GetVelocities(plant_context)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    assert q.shape == (1,)
    # Gravity exerts no torque about the vertical hinges nor along the
    # horizontal slide; for cabinet_bottom the panel's centre of mass is
    # behind the hinge line (x_front + t/2), so gravity presses it closed
    # against the lower limit. All kinds therefore stay at ~0.
    assert abs(q[0]) < 1e-3, q
    assert abs(v[0]) < 1e-2, v


def test_upper_limit_stops_opening(kind):
    p = ObjectParams(kind=kind)
    diagram, plant, _, _ = _build(make_object_sdf(p))
    simulator = Simulator(diagram)
    plant_context = plant.GetMyContextFromRoot(
        simulator.get_mutable_context())
    # A hard fling in the opening direction ends at the upper limit.
    plant.SetVelocities(plant_context, [10.0])
    simulator.AdvanceTo(0.5)
    q = plant.GetPositions(plant_context)[0]
    assert np.isfinite(q)
    assert q == pytest.approx(p.joint_upper_limit, abs=2e-3)


@pytest.mark.parametrize("field_name, kwargs", [
    ("front_width", dict(front_width=-1)),
    ("front_height", dict(front_height=0.0)),
    ("front_thickness", dict(front_thickness=-0.02)),
    ("travel", dict(travel=0)),
    ("max_angle", dict(max_angle=-1.0)),
    ("max_angle", dict(max_angle=4.0)),
    ("moving_mass", dict(moving_mass=-2.0)),
    ("moving_mass", dict(moving_mass=0.0)),
    ("joint_damping", dict(joint_damping=-0.1)),
    ("x_front", dict(x_front=float("nan"))),
    ("kind", dict(kind="fridge")),
    ("handle.length", dict(handle=HandleParams(length=0.5))),
])
def test_validation_names_field(field_name, kwargs):
    with pytest.raises(ValueError, match=field_name.replace(".", r"\.")):
        ObjectParams(**kwargs)


@pytest.mark.parametrize("field_name, kwargs", [
    ("length", dict(length=0.0)),
    ("depth", dict(depth=-0.01)),
    ("height", dict(height=-1)),
    ("standoff", dict(standoff=0.005)),  # less than depth / 2
    ("mu", dict(mu=-0.1)),
    ("mesh_resolution_hint", dict(mesh_resolution_hint=0)),
    ("hunt_crossley_dissipation", dict(hunt_crossley_dissipation=-1)),
])
def test_handle_validation_names_field(field_name, kwargs):
    with pytest.raises(ValueError, match=field_name):
        HandleParams(**kwargs)


def test_validate_method():
    # validate() is public, not only __post_init__'s: it passes valid parameters (returns None)
    # and catches a field made invalid after construction, naming it (with its prefix).
    p, h = ObjectParams(), HandleParams()
    assert p.validate() is None and h.validate() is None
    h.standoff = h.depth / 2
    with pytest.raises(ValueError, match=r"^standoff"):
        h.validate()
    with pytest.raises(ValueError, match=r"^handle\.standoff"):
        h.validate(prefix="handle.")
    p.travel = 0.0
    with pytest.raises(ValueError, match="travel"):
        p.validate()
    p.travel = ObjectParams().travel
    p.validate()
    p.handle.mu = -0.1  # the object checks its handle too
    with pytest.raises(ValueError, match=r"handle\.mu"):
        p.validate()


@pytest.mark.parametrize("default_kind", DEFAULT_SDF_KINDS)
def test_committed_sdf_matches_generator(default_kind):
    # If this fails after an intentional generator change, regenerate with:
    #   python -c \
    #     "from tacman_drake.objects import write_default_sdfs; \
    #      write_default_sdfs("models/objects")"
    path = MODELS_DIR / f"{default_kind}.sdf"
    assert path.read_text() == make_object_sdf(ObjectParams(kind=default_kind))
    # And the committed file loads on its own.
    plant = MultibodyPlant(time_step=0.002)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    Parser(plant).AddModels(str(path))
    plant.Finalize()
    assert plant.HasJointNamed(joint_name(default_kind))
