"""Drake's semantics kept by the systems (found by a Drake developer's review): an output that
reads the time says so in its prerequisites, so what it gives never depends on when something
else read it first; no output claims a feedthrough it does not have; a sensor started at t0 ≠ 0
stamps its first frame with t0."""

import numpy as np
import pytest
from pydrake.multibody.plant import ContactResults
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tacman_drake.catalog import load_scenario
from tacman_drake.controller import TacManController
from tacman_drake.perturb import HandlePushParams
from tacman_drake.sensor import GelSightSensor
from tacman_drake.servo import TacManServo
from tacman_drake.station import HandlePush, MakeTacManStation, station_info

from tactile_inputs import REST, X_GS, X_WG0


def _fixed(method):
    ctx = method.CreateDefaultContext()
    for side in ("left", "right"):
        method.GetInputPort(f"markers_{side}").FixValue(ctx, REST.ravel())
        method.GetInputPort(f"X_GS_{side}").FixValue(ctx, X_GS[side])
    method.GetInputPort("X_WG_measured").FixValue(ctx, X_WG0)
    return ctx


def _force(method, ctx):
    return float(method.GetOutputPort("grasp_force").Eval(ctx)[0])


@pytest.mark.parametrize("cls", [TacManController, TacManServo])
def test_no_output_of_a_tactile_method_has_direct_feedthrough(cls):
    # (the servo's grasp_force once depended on every source: a diagram whose X_WG_measured
    # depended on the squeeze without a delay was refused as an algebraic loop)
    method = cls()
    pairs = [(i, o) for i in range(method.num_input_ports()) for o in range(method.num_output_ports())]
    assert pairs and not any(method.HasDirectFeedthrough(i, o) for i, o in pairs)


def test_the_servos_grasp_force_follows_the_time_whoever_read_it_first():
    servo = TacManServo(grasp_force=16.0, ramp_time=0.2, settle_time=0.4)
    ctx = _fixed(servo)
    ctx.SetTime(0.05)
    early = _force(servo, ctx)  # an observer reads it first, mid-ramp
    ctx.SetTime(0.15)
    assert (early, _force(servo, ctx)) == pytest.approx((4.0, 12.0))  # the ramp 16 N·t/0.2 s, each time


def test_the_paper_controllers_grasp_force_is_held_from_its_first_read_a_documented_limit():
    # docs/limits.md: the paper's controller caches grasp_force with its state (as its records were
    # made); during the 0.2 s ramp the plant gets the ramp at the first read after each tick.
    c = TacManController(grasp_force=16.0, ramp_time=0.2, settle_time=0.4)
    ctx = _fixed(c)
    ctx.SetTime(0.05)
    early = _force(c, ctx)
    ctx.SetTime(0.15)
    assert (early, _force(c, ctx)) == pytest.approx((4.0, 4.0))


def test_a_handle_push_ends_when_its_window_does_whoever_read_it_first():
    scenario = load_scenario("drawer")
    station = MakeTacManStation(scenario)
    plant, info = station.GetSubsystemByName("plant"), station_info(station)
    push = HandlePush(plant, info.object_instance, scenario.object,
                      HandlePushParams(force_W=[0.0, 5.0, 0.0], duration=0.2))
    plant_state = plant.GetPositionsAndVelocities(plant.CreateDefaultContext())

    def forces_at(t, read_first_at=None):
        ctx = push.CreateDefaultContext()
        push.get_input_port().FixValue(ctx, plant_state)
        ctx.get_mutable_discrete_state(0).SetFromVector([0.0])  # the push began at t = 0
        if read_first_at is not None:
            ctx.SetTime(read_first_at)
            push.get_output_port().Eval(ctx)
        ctx.SetTime(t)
        return len(push.get_output_port().Eval(ctx))

    assert (forces_at(0.1), forces_at(0.3)) == (1, 0)
    assert forces_at(0.3, read_first_at=0.1) == 0  # (once 1: the force cached at 0.1, still pushing)


def test_a_sensor_started_at_t0_stamps_its_first_frame_with_t0():
    scenario = load_scenario("drawer")
    station = MakeTacManStation(scenario)
    plant = station.GetSubsystemByName("plant")
    poses = list(plant.get_body_poses_output_port().Eval(plant.CreateDefaultContext()))
    builder = DiagramBuilder()
    sensor = builder.AddSystem(GelSightSensor(plant, "left", scenario.gel,
                                              gripper_instance=station_info(station).gripper))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    sctx = sensor.GetMyContextFromRoot(ctx)
    sensor.get_contact_results_input_port().FixValue(sctx, ContactResults())
    sensor.get_body_poses_input_port().FixValue(sctx, poses)
    ctx.SetTime(1.234)
    simulator = Simulator(diagram, ctx)
    simulator.Initialize()
    assert np.array_equal(sensor.get_frame_stamp_output_port().Eval(sctx), [1.234, 123.0])
    simulator.AdvanceTo(1.2401)  # the next exposure instant, k = 124, a new frame
    assert np.array_equal(sensor.get_frame_stamp_output_port().Eval(sctx), [1.24, 124.0])


@pytest.mark.parametrize("make", [TacManController, TacManServo,
                                  lambda: MakeTacManStation(load_scenario("drawer"))],
                         ids=["TacManController", "TacManServo", "station"])
def test_the_systems_are_double_only_as_the_architecture_page_says(make):
    system = make()
    for convert in (system.ToAutoDiffXd, system.ToSymbolic):
        with pytest.raises(RuntimeError, match="does not support scalar conversion"):
            convert()
