"""Injected faults, closed loop: each ends in a named termination or an error record, the held
command stays finite (and held), and a suite carries on with the next episode."""

import numpy as np
import pytest

from tacman_drake.batch import suite
from tacman_drake.evaluation import run_episode
from tacman_drake.catalog import load_scenario
from tacman_drake.servo import TacManServo

FAULT_TIME = 1.0  # s: after the grasp settled (0.6 s), mid-execution


def _with_fault(kind, side="left", name="drawer"):
    s = load_scenario(name)
    s.sensor.fault.kind, s.sensor.fault.side, s.sensor.fault.start_time = kind, side, FAULT_TIME
    s.validate()
    return s


class CommandLog:
    """A run_episode monitor: the commanded pose at every sample."""

    def __init__(self):
        self.t, self.X = [], []

    def __call__(self, t, view):
        self.t.append(t)
        self.X.append(view.controller.GetOutputPort("X_WG_command").Eval(view.controller_context).GetAsMatrix4())



@pytest.mark.parametrize("method", ["tacman", "servo"])
@pytest.mark.parametrize("kind, side, termination", [
    ("stale", "left", "sensor_stale"),
    ("lost", "right", "fault_markers"),
    ("nan", "left", "fault_markers"),
    ("inf", "right", "fault_markers"),
])
def test_sensor_fault_ends_named_with_the_command_held(method, kind, side, termination):
    log = CommandLog()
    record = run_episode(_with_fault(kind, side), method, simulation_time=2.5, monitor=log)
    assert record["termination"] == termination
    assert "error" not in record and record["command_finite"]
    assert record["fault"]  # says why
    assert record["sim_time_s"] < 2.5  # it stopped on the fault, not on the time cap
    assert f"markers_{side}" in record["fault"]
    assert all(np.all(np.isfinite(X)) for X in log.X)
    # Held, not thrown: the last command is near the one before the fault (a stale pad is only
    # noticed after stale_periods = 15 frame periods without a new sequence number, 0.15 s on the
    # ideal sensor, which the servo covers at up to 0.12 m/s: 18 mm, 23 mm measured with the ticks
    # around it).
    before = [X for t, X in zip(log.t, log.X) if t <= FAULT_TIME][-1]
    assert np.linalg.norm(log.X[-1][:3, 3] - before[:3, 3]) < 0.025
    if kind == "stale":  # detected within stale_periods (0.15 s here) + a few ticks of the freeze
        assert record["sim_time_s"] <= FAULT_TIME + 0.1 + 0.1


def test_every_marker_lost_from_the_start_faults_at_once():
    s = _with_fault("lost", "left")
    s.sensor.fault.start_time = 0.0
    record = run_episode(s, "tacman", simulation_time=1.0)
    assert record["termination"] == "fault_markers" and record["command_finite"]
    assert record["sim_time_s"] <= 0.1


def test_reach_limit_ends_the_servo_named():
    """cabinet_right from the default placement: the arm's reach ends at ≈ 47°; differential IK
    holds and the servo ends reach_limit (not a crash, not a time-out)."""
    record = run_episode(load_scenario("cabinet_right"), "servo", simulation_time=8.0)
    assert record["termination"] == "reach_limit"
    assert record["ik_holds"] > 0 and record["command_finite"] and not record["success"]


def _explode_at(t_fault):
    """A monitor that gives the plant an absurd velocity at t_fault: its next discrete update
    (the SAP step and the mass matrix it factors) throws inside the simulator."""
    def monitor(t, view):
        if abs(t - t_fault) < 1e-9:
            v = np.full(view.plant.num_velocities(), 1e12)
            view.plant.SetVelocities(view.plant_context, v)
    return monitor


@pytest.mark.parametrize("method", ["servo", "preplanned"])
def test_plant_failure_mid_episode_is_an_error_record(method):
    record = run_episode(load_scenario("drawer"), method, simulation_time=2.0, monitor=_explode_at(1.0))
    assert record["termination"] == "simulator_error"
    assert "RuntimeError" in record["error"]
    assert record["success"] is False and record["time_to_success_s"] is None
    assert record["sim_time_s"] == pytest.approx(1.0, abs=0.05)
    assert record["command_finite"]


@pytest.mark.parametrize("hook", ["monitor", "step_monitor", "progress"])
def test_a_callers_monitor_exception_reaches_the_caller_not_a_record(hook):
    """A bug in the caller's own monitor is theirs to see: run_episode re-raises it as it is
    (with its own cause) instead of ending the episode in a simulator_error record."""
    def broken(t, *args):
        if t > 0.3:
            try:
                {}["typo"]
            except KeyError as e:
                raise ValueError("the caller's bug") from e

    with pytest.raises(ValueError, match="the caller's bug") as info:
        run_episode(load_scenario("drawer"), "preplanned", simulation_time=1.0, **{hook: broken})
    assert isinstance(info.value.__cause__, KeyError)


def test_controller_exception_is_an_error_record(monkeypatch):
    original = TacManServo._servo

    def broken(self, s, *args):
        if args[-1] > FAULT_TIME:
            raise ZeroDivisionError("injected")
        return original(self, s, *args)

    monkeypatch.setattr(TacManServo, "_servo", broken)
    record = run_episode(load_scenario("drawer"), "servo", simulation_time=2.0)
    assert record["termination"] == "controller_error"
    assert "ZeroDivisionError: injected" in record["error"]
    assert record["success"] is False and record["command_finite"]


def test_non_finite_progress_is_an_error_record_not_a_result(monkeypatch):
    from tacman_drake.objects import ObjectKinematics

    original = ObjectKinematics.progress
    calls = [0]

    def nan_after(self, q):  # the ground truth turns non-finite after half a second
        calls[0] += 1
        return float("nan") if calls[0] > 10 else original(self, q)

    monkeypatch.setattr(ObjectKinematics, "progress", nan_after)
    record = run_episode(load_scenario("drawer"), "servo", simulation_time=1.5)
    assert record["termination"] == "nonfinite_state" and "error" in record
    assert record["sr_w"] is None and record["progress"] is None and record["success"] is False
    stats = suite.summarize([{**record, "category": "prismatic", "key": "k"}])
    (cell,) = stats.values()
    assert cell.n == 0 and cell.errors == 1  # never averaged


def _faulty_runner(spec):
    """A real episode; the first scenario's plant explodes mid-episode."""
    from tacman_drake.perturb import with_perturbations  # noqa: F401 (the runner's imports)

    monitor = _explode_at(0.5) if spec["scenario"] == "prismatic_0" else None
    return run_episode(load_scenario(spec["scenario"]), spec["method"], simulation_time=0.8,
                       stop_on_success=True, monitor=monitor)


def test_eval_carries_on_after_a_failed_episode(tmp_path):
    out = tmp_path / "e.jsonl"
    result = suite.run_suite("smoke", ["servo"], workers=1, out=out, only="prismatic_0,revolute_0",
                             runner=_faulty_runner, progress=False)
    records = [r for r in result.records]
    assert [r["scenario"] for r in records] == ["prismatic_0", "revolute_0"]
    assert records[0]["termination"] == "simulator_error" and "error" in records[0]
    assert "error" not in records[1] and records[1]["sim_time_s"] == pytest.approx(0.8)
    assert result.errors == 1


@pytest.mark.parametrize("method", ["tacman", "servo"])
def test_a_non_finite_pose_at_initialization_faults_with_no_pose_to_hold(method):
    """No finite X_WG_measured at initialization (an LCM controller started before the robot's
    first state message): FAULT naming the port, and the command non-finite — there is no pose to
    hold — rather than a made-up pose; the station refuses such a command (next test)."""
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.systems.analysis import Simulator

    from tactile_inputs import REST, X_GS
    from tacman_drake.controller import TacManController
    from tacman_drake.schema import Stage, Termination

    scenario = load_scenario("drawer")
    system = TacManController(scenario.controller) if method == "tacman" else TacManServo(scenario.controller)
    ctx = system.CreateDefaultContext()
    for side in ("left", "right"):
        system.GetInputPort(f"markers_{side}").FixValue(ctx, REST.ravel())
        system.GetInputPort(f"X_GS_{side}").FixValue(ctx, X_GS[side])
    system.GetInputPort("X_WG_measured").FixValue(ctx, RigidTransform(RollPitchYaw(np.pi, 0, 0),
                                                                      [np.nan, 0.0, 0.4]))
    sim = Simulator(system, ctx)
    sim.AdvanceTo(0.5)
    assert system.GetOutputPort("stage").Eval(ctx)[0] == Stage.FAULT
    assert system.GetOutputPort("termination").Eval(ctx)[0] == Termination.FAULT_MARKERS
    assert "X_WG_measured is not finite at initialization" in system.fault_message(ctx)
    assert not np.all(np.isfinite(system.GetOutputPort("X_WG_command").Eval(ctx).GetAsMatrix4()))


def test_the_station_holds_the_arm_on_a_non_finite_command():
    """A NaN in X_WG_command is refused by the station's differential IK (status code 3, a hold
    counted) instead of reaching Drake's QP, which aborts the process on it."""
    from pydrake.math import RigidTransform

    from tactile_inputs import open_loop_station

    station, ctx, sim = open_loop_station(load_scenario("drawer"))
    plant = station.GetSubsystemByName("plant")
    q0 = plant.GetPositions(plant.GetMyContextFromRoot(ctx)).copy()
    X = station.GetInputPort("X_WG_command").Eval(ctx).GetAsMatrix4()
    X[0, 3] = np.nan
    station.GetInputPort("X_WG_command").FixValue(ctx, RigidTransform(X))
    sim.AdvanceTo(0.3)
    code, holds = station.GetOutputPort("diff_ik_status").Eval(ctx)
    assert code == 3 and holds >= 25  # every 10 ms period of the 0.3 s held
    arm = slice(0, 7)
    q = plant.GetPositions(plant.GetMyContextFromRoot(ctx))
    assert np.all(np.isfinite(q)) and np.max(np.abs(q[arm] - q0[arm])) < 2e-3  # rad: held where it was


def test_the_impedance_station_holds_its_last_finite_equilibrium_on_a_non_finite_command():
    """With the torque-controlled arm (the impedance baseline's station) a NaN in X_WG_command
    used to become a NaN torque; the impedance law now refuses it, keeps the last finite
    equilibrium — here 1 cm above the start, not the start pose it began with — (status code 3,
    every plant step counted) and takes a finite command again."""
    from pydrake.math import RigidTransform

    from tactile_inputs import open_loop_station

    scenario = load_scenario("drawer", overlays=["arm.control=impedance"])
    station, ctx, sim = open_loop_station(scenario, grasp_force=0.0)  # open: the arm moves freely
    X_G = station.GetOutputPort("X_WG_measured")
    z0 = X_G.Eval(ctx).translation()[2]
    X = station.GetInputPort("X_WG_command").Eval(ctx).GetAsMatrix4()
    X[2, 3] += 0.01  # a finite equilibrium 1 cm up
    station.GetInputPort("X_WG_command").FixValue(ctx, RigidTransform(X))
    sim.AdvanceTo(1.0)
    up = RigidTransform(X_G.Eval(ctx))  # a copy: Eval returns the cache entry itself
    assert up.translation()[2] - z0 > 0.008  # m: it went up
    code, refused = station.GetOutputPort("diff_ik_status").Eval(ctx)
    assert code == 0 and refused == 0
    X_bad = X.copy()
    X_bad[2, 3] = np.inf
    station.GetInputPort("X_WG_command").FixValue(ctx, RigidTransform(X_bad))
    sim.AdvanceTo(1.3)
    code, refused = station.GetOutputPort("diff_ik_status").Eval(ctx)
    assert code == 3 and refused == pytest.approx(0.3 / scenario.plant_config.time_step, abs=1)
    plant = station.GetSubsystemByName("plant")
    assert np.all(np.isfinite(plant.GetPositions(plant.GetMyContextFromRoot(ctx))))
    drift = np.linalg.norm(X_G.Eval(ctx).translation() - up.translation())
    assert drift < 1e-3  # m: held 1 cm up, where the last finite command put it
    X[2, 3] -= 0.01  # a finite command again: back down
    station.GetInputPort("X_WG_command").FixValue(ctx, RigidTransform(X))
    sim.AdvanceTo(2.3)
    code, after = station.GetOutputPort("diff_ik_status").Eval(ctx)
    assert code == 0 and after == refused
    assert up.translation()[2] - X_G.Eval(ctx).translation()[2] > 0.008  # it follows again
