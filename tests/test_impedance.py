"""Tests for tacman_drake.impedance: the Cartesian impedance law, the impedance-controlled station
arm (``arm.control = "impedance"``) and the impedance-pull baseline of §V-B.

Run: PYTHONPATH=. python -m pytest -q tests/test_impedance.py   (≈ 40–60 s; the two closed-loop
episodes are most of it).
"""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tacman_drake.baselines import GraspForceRamp
from tacman_drake.impedance import (
    ImpedancePullController,
    closed_loop_spectral_radius,
    critical_damping,
    impedance_scenario,
    impedance_torque,
    impedance_wrench,
    inertia_and_damping,
    make_impedance_pull,
    modal_frequencies,
    nullspace_torque,
    operational_space_inertia,
    rotation_error,
    stiffness_matrix,
)
from tacman_drake.objects import joint_name
from tacman_drake.scenario import ArmParams
from tacman_drake.catalog import load_scenario
from tacman_drake.station import MakeTacManStation, station_info

CONTACT_EPSILON = 0.25e-3  # m: a marker with ΔN above this touches


def _Rz(a):
    return RotationMatrix.MakeZRotation(a).matrix()


def _random_rotations(n, seed=0):
    rng = np.random.default_rng(seed)
    return [RotationMatrix(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3))).matrix() for _ in range(n)]


def _random_spd(n, rng, scale=1.0):
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T + n * np.eye(n))


# ---------------------------------------------------------------------------------------------
# Pure math.


def test_rotation_error_hand_values():
    np.testing.assert_allclose(rotation_error(np.eye(3), np.eye(3)), 0.0, atol=1e-15)
    # desired = current turned 0.3 rad about world z: e_R = 0.3·z, whatever the current is
    R_WG = _random_rotations(1)[0]
    np.testing.assert_allclose(rotation_error(_Rz(0.3) @ R_WG, R_WG), [0, 0, 0.3], atol=1e-12)
    np.testing.assert_allclose(rotation_error(R_WG, _Rz(0.3) @ R_WG), [0, 0, -0.3], atol=1e-12)
    # tiny angles take the small-angle branch
    np.testing.assert_allclose(rotation_error(_Rz(1e-9), np.eye(3)), [0, 0, 1e-9], rtol=1e-6)


@pytest.mark.parametrize("angle", [0.7, 2.0, math.pi - 1e-3, math.pi - 1e-6, math.pi])
def test_rotation_error_matches_drake_angle_axis(angle):
    rng = np.random.default_rng(3)
    for R_WG in _random_rotations(5, seed=int(angle * 1000)):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        R_err = RotationMatrix(AngleAxis(angle, axis)).matrix()
        e = rotation_error(R_err @ R_WG, R_WG)
        assert np.linalg.norm(e) == pytest.approx(angle, abs=1e-9)
        if angle < math.pi:  # at exactly π, ±axis are the same rotation
            np.testing.assert_allclose(e, angle * axis, atol=1e-6)
        # e is a valid log: exp(e) reproduces the error rotation
        n = np.linalg.norm(e)
        np.testing.assert_allclose(RotationMatrix(AngleAxis(n, e / n)).matrix(), R_err, atol=1e-9)


def test_impedance_wrench_hand_computed():
    # 0.1 rad about z to go, p_d − p = (10, 0, −2) mm, ω_z = 0.5 rad/s, v_x = 0.1 m/s
    K_r, K_t = 30.0, 800.0
    D = [0.4, 0.4, 0.4, 100.0, 100.0, 100.0]
    R_WG = np.eye(3)
    p_WG = np.array([0.5, 0.1, 0.3])
    F = impedance_wrench(_Rz(0.1), p_WG + [0.01, 0.0, -0.002], R_WG, p_WG, [0, 0, 0.5, 0.1, 0, 0],
                         K_r, K_t, D)
    # torque_z = 30·0.1 − 0.4·0.5 = 2.8 N·m; f_x = 800·0.01 − 100·0.1 = −2 N; f_z = 800·(−0.002) = −1.6 N
    np.testing.assert_allclose(F, [0, 0, 2.8, -2.0, 0, -1.6], atol=1e-12)
    # a full 6×6 D gives the same as its diagonal
    np.testing.assert_allclose(
        impedance_wrench(_Rz(0.1), p_WG + [0.01, 0.0, -0.002], R_WG, p_WG, [0, 0, 0.5, 0.1, 0, 0],
                         K_r, K_t, np.diag(D)), F, atol=1e-12)
    assert np.array_equal(stiffness_matrix(K_r, K_t), np.diag([30.0] * 3 + [800.0] * 3))


def test_critical_damping_one_mode_is_2_zeta_sqrt_km():
    m = np.array([1.2e-3, 0.15, 0.16, 2.7, 2.8, 4.8])  # kg·m², kg (decoupled)
    K = stiffness_matrix(30.0, 800.0)
    for zeta in (0.5, 1.0):
        D = critical_damping(np.diag(m), K, zeta)
        np.testing.assert_allclose(D, np.diag(2 * zeta * np.sqrt(np.diag(K) * m)), rtol=1e-12, atol=1e-14)


def test_critical_damping_gives_every_coupled_mode_ratio_zeta():
    rng = np.random.default_rng(1)
    Lambda = _random_spd(6, rng, 0.1)
    K = stiffness_matrix(30.0, 800.0)
    D = critical_damping(Lambda, K, 0.7)
    np.testing.assert_allclose(D, D.T, atol=1e-9)
    # modal coordinates: ΦᵀΛΦ = I, ΦᵀKΦ = Ω²  ⇒  ΦᵀDΦ = 2ζΩ
    L = np.linalg.cholesky(Lambda)
    w2, U = np.linalg.eigh(np.linalg.inv(L) @ K @ np.linalg.inv(L).T)
    Phi = np.linalg.inv(L).T @ U
    np.testing.assert_allclose(Phi.T @ D @ Phi, np.diag(2 * 0.7 * np.sqrt(w2)), atol=1e-8 * np.sqrt(w2.max()))
    np.testing.assert_allclose(modal_frequencies(Lambda, K), np.sqrt(w2), rtol=1e-9)


def test_inertia_and_damping_matches_the_reference_functions():
    rng = np.random.default_rng(2)
    M = _random_spd(7, rng, 0.05)
    J = rng.standard_normal((6, 7))
    K = stiffness_matrix(30.0, 800.0)
    Minv, Lambda, D = inertia_and_damping(J, M, K, 1.0)
    np.testing.assert_allclose(Minv, np.linalg.inv(M), rtol=1e-10)
    np.testing.assert_allclose(Lambda, operational_space_inertia(J, M), rtol=1e-8)
    np.testing.assert_allclose(D, critical_damping(Lambda, K, 1.0), rtol=1e-7, atol=1e-10)


def test_nullspace_torque_moves_no_task_coordinate():
    rng = np.random.default_rng(4)
    M = _random_spd(7, rng, 0.05)
    J = rng.standard_normal((6, 7))
    Lambda = operational_space_inertia(J, M)
    tau_n = nullspace_torque(J, M, Lambda, rng.standard_normal(7))
    assert np.linalg.norm(tau_n) > 1e-3
    np.testing.assert_allclose(J @ np.linalg.solve(M, tau_n), 0.0, atol=1e-10)  # no acceleration of G
    # a pure task-space torque Jᵀf has no null-space part
    np.testing.assert_allclose(nullspace_torque(J, M, Lambda, J.T @ rng.standard_normal(6)), 0.0, atol=1e-9)
    # impedance_torque = JᵀF + g + projected posture torque
    F, g = rng.standard_normal(6), rng.standard_normal(7)
    q, v, q_post = rng.standard_normal(7), rng.standard_normal(7), rng.standard_normal(7)
    expected = J.T @ F + g + nullspace_torque(J, M, Lambda, 2.0 * (q_post - q) - 1.0 * v)
    np.testing.assert_allclose(impedance_torque(J, M, g, F, q, v, q_post, 2.0, 1.0), expected, atol=1e-10)


def test_spectral_radius_reproduces_the_one_mode_stability_bound():
    # symplectic Euler with explicit spring-damper: stable iff ω²h² + 4ζωh < 4 (ωh < 2√2 − 2 at ζ = 1)
    m, h = 1.2e-3, 0.003
    bound = 2 * math.sqrt(2) - 2
    for omega_h, stable in ((0.95 * bound, True), (1.05 * bound, False)):
        k = m * (omega_h / h) ** 2
        r = closed_loop_spectral_radius(np.array([[m]]), np.eye(1), np.array([[k]]),
                                        np.array([[2 * math.sqrt(k * m)]]), 0.0, 0.0, h)
        assert (r < 1.0) == stable, (omega_h, r)
    # implicit joint damping only helps
    k = m * (1.05 * bound / h) ** 2
    r = closed_loop_spectral_radius(np.array([[m]]), np.eye(1), np.array([[k]]),
                                    np.array([[2 * math.sqrt(k * m)]]), 0.0, 0.0, h, joint_damping=0.05)
    assert r < 1.0


# ---------------------------------------------------------------------------------------------
# The pull controller (no simulation).


def test_pull_controller_path():
    X_WG0 = RigidTransform(RotationMatrix(RollPitchYaw(0.1, -0.2, 0.3)), [0.7, 0.1, 0.4])
    pull = ImpedancePullController(X_WG0, GraspForceRamp(16.0, 0.2), 0.6, direction_G=[0, 0, -2.0],
                                   speed=0.05, distance=0.2)
    context = pull.CreateDefaultContext()
    r_W = -X_WG0.rotation().matrix()[:, 2]  # −z of G, in W
    np.testing.assert_allclose(pull.direction_W, r_W, atol=1e-15)
    for t, s, f in ((0.0, 0.0, 0.0), (0.1, 0.0, 8.0), (0.6, 0.0, 16.0), (1.6, 0.05, 16.0),
                    (4.6, 0.2, 16.0), (9.0, 0.2, 16.0)):
        context.SetTime(t)
        X = pull.GetOutputPort("X_WG_command").Eval(context)
        np.testing.assert_allclose(X.translation(), X_WG0.translation() + s * r_W, atol=1e-12)
        assert np.array_equal(X.rotation().matrix(), X_WG0.rotation().matrix())
        assert pull.GetOutputPort("grasp_force").Eval(context)[0] == pytest.approx(f)
    assert pull.finish_time() == pytest.approx(0.6 + 0.2 / 0.05)


@pytest.mark.parametrize("kwargs, field", [
    ({"direction_G": [0, 0, 0]}, "direction_G"),
    ({"direction_G": [1, 0]}, "direction_G"),
    ({"speed": 0.0}, "speed"),
    ({"distance": -0.1}, "distance"),
    ({"speed": float("nan")}, "speed"),
])
def test_pull_controller_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ImpedancePullController(RigidTransform(), GraspForceRamp(1.0, 0.1), 0.5, **kwargs)
    with pytest.raises(ValueError, match="t_start"):
        ImpedancePullController(RigidTransform(), GraspForceRamp(1.0, 0.1), -1.0)


def test_make_impedance_pull_uses_the_scenario():
    scenario = load_scenario("drawer")
    pull = make_impedance_pull(scenario, RigidTransform(), distance=0.3)
    t0 = scenario.grasp.ramp_time + scenario.grasp.settle_time
    assert pull.finish_time() == pytest.approx(t0 + 0.3 / scenario.run.pull_speed)
    np.testing.assert_allclose(pull.direction_W, [0, 0, -1])  # TacManParams.direction_G, G = W here


# ---------------------------------------------------------------------------------------------
# The station's arm.


def _impedance(name="drawer", **arm):
    scenario = impedance_scenario(load_scenario(name))
    if arm:
        scenario.arm = dataclasses.replace(scenario.arm, **arm)
    return scenario


@pytest.fixture(scope="module")
def drawer_station():
    scenario = _impedance()
    station = MakeTacManStation(scenario)
    info = station_info(station)
    return scenario, station, info


@pytest.mark.parametrize("field, value, message", [
    ("control", "torque", "arm.control must be position or impedance"),
    ("impedance_translational_stiffness", -800.0, "arm.impedance_translational_stiffness"),
    ("impedance_rotational_stiffness", 0.0, "arm.impedance_rotational_stiffness"),
    ("impedance_damping_ratio", float("nan"), "arm.impedance_damping_ratio"),
    ("impedance_nullspace_damping", -1.0, "arm.impedance_nullspace_damping"),
])
def test_bad_arm_parameters_are_rejected(field, value, message):
    arm = dataclasses.replace(ArmParams(), **{field: value})
    with pytest.raises(ValueError, match=message):
        arm.validate()
    scenario = load_scenario("drawer")
    scenario.arm = arm
    with pytest.raises(ValueError, match=message):
        MakeTacManStation(scenario)


def test_impedance_fields_load_from_yaml():
    scenario = load_scenario(text="name: d\narm:\n  control: impedance\n"
                                  "  impedance_translational_stiffness: 1.0e3\n")
    assert scenario.arm.control == "impedance"
    assert scenario.arm.impedance_translational_stiffness == 1000.0
    assert scenario.arm.impedance_rotational_stiffness == ArmParams().impedance_rotational_stiffness


def test_unstable_gains_are_rejected():
    # K_r = 200 N·m/rad: ω·h ≈ 1.3 on the 1.0e-3 kg·m² wrist roll at h = 3 ms (explicit torque)
    with pytest.raises(ValueError, match="spectral radius"):
        MakeTacManStation(_impedance(impedance_rotational_stiffness=200.0))


def test_default_is_position_control():
    scenario = load_scenario("drawer")
    assert scenario.arm.control == "position"
    station = MakeTacManStation(scenario)
    info = station_info(station)
    assert station.HasSubsystemNamed("diff_ik") and not station.HasSubsystemNamed("arm_impedance")
    plant = station.GetSubsystemByName("plant")
    assert all(plant.get_joint_actuator(i).has_controller() for i in plant.GetJointActuatorIndices(info.arm))


def test_impedance_station_structure(drawer_station):
    _, station, info = drawer_station
    assert station.HasSubsystemNamed("arm_impedance")
    assert not station.HasSubsystemNamed("diff_ik") and not station.HasSubsystemNamed("gravity_compensation")
    names = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    assert names == {"X_WG_command", "grasp_force"}
    plant = station.GetSubsystemByName("plant")
    # the arm is torque-controlled (no joint PD); the gel's shear joints keep theirs
    assert not any(plant.get_joint_actuator(i).has_controller()
                   for i in plant.GetJointActuatorIndices(info.arm))
    assert any(plant.get_joint_actuator(i).has_controller()
               for i in plant.GetJointActuatorIndices(info.gripper))


def _free_space_run(station, info, X_WG_command, times, external=None):
    """Gripper open, command fixed; returns X_WG_measured and arm velocity at ``times``."""
    context = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(context, X_WG_command)
    station.GetInputPort("grasp_force").FixValue(context, [0.0])
    plant = station.GetSubsystemByName("plant")
    if external is not None:
        plant.get_applied_spatial_force_input_port().FixValue(plant.GetMyContextFromRoot(context), [external])
    simulator = Simulator(station, context)
    simulator.Initialize()
    out = []
    for t in times:
        simulator.AdvanceTo(t)
        out.append((RigidTransform(station.GetOutputPort("X_WG_measured").Eval(context)),  # a copy:
                    station.GetOutputPort("arm_state").Eval(context)[7:].copy()))  # Eval aliases the cache
    F = station.GetSubsystemByName("arm_impedance").GetOutputPort("F_G_W").Eval(
        station.GetSubsystemByName("arm_impedance").GetMyContextFromRoot(context))
    return out, F


def _errors(X_cmd, X):
    return (np.linalg.norm(X_cmd.translation() - X.translation()),
            np.linalg.norm(rotation_error(X_cmd.rotation().matrix(), X.rotation().matrix())))


def test_holds_the_start_pose_for_five_seconds(drawer_station):
    # gravity is compensated with the gripper's true payload, so G stays put: no sag, no drift
    _, station, info = drawer_station
    times = np.arange(0.25, 5.0 + 1e-9, 0.25)
    out, _ = _free_space_run(station, info, info.X_WG0, times)
    for t, (X, v) in zip(times, out):
        dp, dR = _errors(info.X_WG0, X)
        assert dp < 10e-6 and dR < 0.1e-3, (t, dp, dR)
    assert np.linalg.norm(out[-1][1]) < 1e-5  # rad/s: at rest
    assert np.linalg.norm(out[-1][1]) <= np.linalg.norm(out[len(out) // 2][1])  # settling, not growing


@pytest.mark.parametrize("delta_W", [[-0.01, 0.0, 0.0], [0.0, 0.01, 0.0]])
def test_converges_to_an_offset_command_without_overshoot(drawer_station, delta_W):
    # free space (back from, or along, the handle bar): the equilibrium is the command itself
    _, station, info = drawer_station
    X_cmd = RigidTransform(info.X_WG0.rotation(), info.X_WG0.translation() + delta_W)
    times = np.arange(0.01, 2.0 + 1e-9, 0.01)
    out, _ = _free_space_run(station, info, X_cmd, times)
    u = np.asarray(delta_W) / np.linalg.norm(delta_W)
    progress = np.array([(X.translation() - info.X_WG0.translation()) @ u for X, _ in out])
    assert progress.max() < 0.0105  # ζ = 1: ≤ 5 % overshoot of the 10 mm step
    assert 0.002 < progress[9] < 0.009  # 0.1 s: it takes tens of ms (ω ≈ 13–17 rad/s), not one step
    dp, dR = _errors(X_cmd, out[-1][0])
    assert dp < 20e-6 and dR < 0.1e-3, (dp, dR)


def test_static_deflection_matches_the_stiffness(drawer_station):
    # a known external wrench at G: displacement F/K_t, rotation τ/K_r, impedance wrench = −external
    scenario, station, info = drawer_station
    plant = station.GetSubsystemByName("plant")
    base = plant.GetBodyByName("gripper_base", info.gripper)
    p_BG = plant.GetFrameByName("grasp_frame", info.gripper).GetFixedPoseInBodyFrame().translation()
    force_W, torque_W = np.array([0.0, 4.0, 0.0]), np.array([0.0, 0.0, 0.2])  # N (along the bar), N·m
    ext = ExternallyAppliedSpatialForce()
    ext.body_index = base.index()
    ext.p_BoBq_B = p_BG
    ext.F_Bq_W = SpatialForce(torque_W, force_W)
    out, F = _free_space_run(station, info, info.X_WG0, [3.0], external=ext)
    X = out[0][0]
    a = scenario.arm
    # 5 mm and 6.7 mrad expected; within 1 % (measured: 4.99999 mm, 6.6667 mrad)
    np.testing.assert_allclose(X.translation() - info.X_WG0.translation(),
                               force_W / a.impedance_translational_stiffness, atol=0.01 * 5e-3)
    np.testing.assert_allclose(rotation_error(X.rotation().matrix(), info.X_WG0.rotation().matrix()),
                               torque_W / a.impedance_rotational_stiffness, atol=0.01 * 6.7e-3)
    np.testing.assert_allclose(F, -np.concatenate([torque_W, force_W]), atol=0.01)


# ---------------------------------------------------------------------------------------------
# Closed loop: the impedance pull on the drawer (works) and the door (fails, as §V-B reports).


def _pull_episode(name, distance, t_end, stop):
    scenario = _impedance(name)
    station = MakeTacManStation(scenario)
    info = station_info(station)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    pull = builder.AddNamedSystem("impedance_pull", make_impedance_pull(scenario, info.X_WG0, distance))
    builder.Connect(pull.GetOutputPort("X_WG_command"), station.GetInputPort("X_WG_command"))
    builder.Connect(pull.GetOutputPort("grasp_force"), station.GetInputPort("grasp_force"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    station_context = station.GetMyContextFromRoot(context)
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    joint = plant.GetJointByName(joint_name(scenario.object.kind), info.object_instance)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    rows = []
    t = 0.0
    while t < t_end - 1e-9:
        t = round(t + 0.05, 6)
        simulator.AdvanceTo(t)
        touching = min(int((station.GetOutputPort(f"markers_{s}").Eval(station_context).reshape(-1, 3)[:, 0]
                            >= CONTACT_EPSILON).sum()) for s in ("left", "right"))
        rows.append((t, joint.GetOnePosition(plant_context), touching))
        if stop(rows):
            break
    return scenario, pull, np.array(rows)


@pytest.fixture(scope="module")
def drawer_pull():
    return _pull_episode("drawer", 0.3, 9.0, lambda rows: rows[-1][1] >= 0.25)


@pytest.fixture(scope="module")
def door_pull():
    # stop 0.5 s after both pads lost the handle
    def lost(rows):
        return len(rows) > 10 and rows[-1][0] > 1.0 and all(r[2] == 0 for r in rows[-10:])
    return _pull_episode("cabinet_left", 0.4, 10.0, lost)


def test_impedance_pull_opens_the_drawer(drawer_pull):
    scenario, pull, rows = drawer_pull
    t, q, touching = rows.T
    assert q[-1] >= 0.25  # the 250 mm success threshold
    # at 0.04 m/s from t_start, lagging the equilibrium by ≈ D·u/K_t ≈ 6 mm (≈ 0.15 s)
    t_ideal = pull.finish_time() - (0.3 - 0.25) / scenario.run.pull_speed
    assert t[-1] <= t_ideal + 0.5, t[-1]
    held = t >= scenario.grasp.ramp_time + scenario.grasp.settle_time
    assert np.all(touching[held] >= 8)  # the grasp held all the way


def test_impedance_pull_loses_the_door(door_pull):
    _, _, rows = door_pull
    t, q, touching = rows.T
    assert math.radians(10) < q.max() < math.radians(60), math.degrees(q.max())  # opens, but not to 60°
    assert touching[-1] == 0  # the straight pull dragged the pads off the handle
    lost_at = t[np.argmax(touching == 0)]
    assert lost_at < 8.0


def test_nullspace_damping_is_halved_where_the_wrist_makes_it_unstable():
    # prismatic_6's start pose: the self-motion is mostly the wrist (≈ 0.4 g·m²); with the default
    # D_n = 1 N·m·s/rad the sampled loop has radius 2.35, with 0.5 it is stable. The drawer's is
    # stable as given and keeps it.
    from tacman_drake.evaluation import run_episode
    from tacman_drake.impedance import impedance_scenario

    def info(s):
        return station_info(MakeTacManStation(s))

    assert info(impedance_scenario(load_scenario("prismatic_6"))).impedance_nullspace_damping == 0.5
    assert info(_impedance()).impedance_nullspace_damping == ArmParams().impedance_nullspace_damping
    assert info(load_scenario("drawer")).impedance_nullspace_damping is None  # position control: no such law
    record = run_episode(load_scenario("prismatic_6"), "impedance", simulation_time=1.0)
    assert record["impedance_nullspace_damping_used"] == 0.5
    assert "impedance_nullspace_damping_used" not in run_episode(load_scenario("drawer"), "impedance",
                                                                 simulation_time=0.2)
    assert record["initial_contact"]["n_markers_left"] > 0  # grasped, and the arm did not blow up
