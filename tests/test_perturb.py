"""Perturbations: the draws against their definitions (angles, magnitudes, planes, the combined
friction), reproducible and independent streams, bad input named; and in the physics, the
sensor's latency and frame drops and the handle push against analytic values."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from tacman_drake.perturb import (PERTURB_FIELDS, PerturbParams, apply_perturbations, parse_perturb,
                                  with_perturbations)
from tacman_drake.scenario import ScenarioError
from tacman_drake.catalog import load_scenario
from tacman_drake.station import MakeTacManStation, station_info

from tactile_inputs import open_loop_station


def _resolved(name="drawer", seed=0, **values):
    s = with_perturbations(load_scenario(name), values)
    s.run.seed = seed
    return apply_perturbations(s)


@pytest.mark.parametrize("deg", [10.0, 20.0, 30.0])
def test_direction_is_turned_by_the_angle_about_an_axis_perpendicular_to_r(deg):
    r0 = np.array(load_scenario("drawer").controller.direction_G)
    s, draws = _resolved(direction_deg=deg)
    r = np.array(s.controller.direction_G)
    axis = np.array(draws["direction_axis_G"])
    assert math.degrees(math.acos(np.clip(r @ r0, -1, 1))) == pytest.approx(deg, abs=1e-9)
    assert abs(axis @ r0) < 1e-6 and np.linalg.norm(axis) == pytest.approx(1.0, abs=1e-6)
    assert np.linalg.norm(r) == pytest.approx(1.0)


def test_grasp_offset_has_the_magnitude_and_lies_in_the_bar_plane():
    s, draws = _resolved(grasp_offset_mm=10.0)
    d = np.array(s.grasp.offset_G)
    assert np.linalg.norm(d) == pytest.approx(0.010)
    assert d[0] == 0.0  # G's x is the closing axis: the offset stays in the y–z (bar) plane
    np.testing.assert_allclose(1e-3 * np.array(draws["grasp_offset_G_mm"]), d, atol=1e-7)


@pytest.mark.parametrize("scale", [0.5, 1.5])
def test_mu_scale_scales_the_combined_contact_friction(scale):
    base = load_scenario("drawer")
    s, _ = _resolved(mu_scale=scale)

    def combined(a, b):
        return 2 * a * b / (a + b)

    assert combined(s.gel.mu, s.object.handle.mu) == pytest.approx(
        scale * combined(base.gel.mu, base.object.handle.mu))


def test_mu_scale_beyond_the_combination_limit_is_named():
    with pytest.raises(ValueError, match="mu_scale"):
        _resolved(mu_scale=2.5)


def test_mass_and_damping_scale_the_moving_part():
    base = load_scenario("cabinet_left").object
    s, _ = _resolved("cabinet_left", mass_scale=3.0, damping_scale=3.0)
    assert s.object.resolved_moving_mass == pytest.approx(3 * base.resolved_moving_mass)
    assert s.object.resolved_joint_damping == pytest.approx(3 * base.resolved_joint_damping)
    pb = load_scenario("pb2_0").object.playboard
    s, _ = _resolved("pb2_0", mass_scale=3.0, damping_scale=3.0)
    assert s.object.playboard.train_mass == pytest.approx(3 * pb.train_mass)
    assert s.object.playboard.rotational_damping == pytest.approx(3 * pb.rotational_damping)


def test_sensor_fields_combine_with_the_scenarios_own():
    s = load_scenario("drawer")
    s.sensor.noise_std, s.sensor.dropout = 3e-5, 0.1
    s = with_perturbations(s, {"noise_mm": 0.04, "dropout": 0.2, "latency_ms": 20, "frame_drop": 0.1})
    r, _ = apply_perturbations(s)
    assert r.sensor.noise_std == pytest.approx(5e-5)  # √(0.03² + 0.04²) mm
    assert r.sensor.dropout == pytest.approx(1 - 0.9 * 0.8)
    assert r.sensor.latency == pytest.approx(0.02) and r.sensor.frame_drop == pytest.approx(0.1)


def test_push_has_the_magnitude_and_a_start_in_the_window():
    s, draws = _resolved(push_n=15.0)
    assert np.linalg.norm(s.handle_push.force_W) == pytest.approx(15.0)
    assert 0.25 <= s.handle_push.start_fraction <= 0.75 and s.handle_push.duration == 0.2


def test_draws_are_reproducible_per_seed_and_streams_are_independent():
    a, da = _resolved(direction_deg=20, seed=3)
    b, db = _resolved(direction_deg=20, seed=3)
    c, dc = _resolved(direction_deg=20, seed=4)
    d, dd = _resolved(direction_deg=20, push_n=5, grasp_offset_mm=5, seed=3)
    assert da["direction_G"] == db["direction_G"] != dc["direction_G"]
    assert dd["direction_G"] == da["direction_G"]  # adding perturbations leaves r's draw alone


def test_resolved_scenario_resolves_to_itself_and_nothing_requested_is_the_identity():
    s, _ = _resolved(direction_deg=20, push_n=5)
    again, draws = apply_perturbations(s)
    assert again is s and draws == {}
    plain = load_scenario("drawer")
    assert apply_perturbations(plain) == (plain, {})


@pytest.mark.parametrize("text, words", [
    ("direction_deg=abc", "expected a number"),
    ("bogus=1", "unknown perturbation 'bogus'"),
    ("noise_mm=1,noise_mm=2", "given twice"),
    ("noise_mm", "expected K=V"),
])
def test_parse_perturb_names_the_bad_item(text, words):
    with pytest.raises(ValueError, match=words):
        parse_perturb(text)


@pytest.mark.parametrize("values, field", [
    ({"direction_deg": -5}, "perturb.direction_deg"),
    ({"dropout": 1.0}, "perturb.dropout"),
    ({"mass_scale": 0.0}, "perturb.mass_scale"),
    ({"push_n": float("nan")}, "perturb.push_n"),
])
def test_bad_values_are_named(values, field):
    with pytest.raises(ValueError, match=field):
        with_perturbations(load_scenario("drawer"), values)


def test_yaml_perturb_block_is_validated():
    with pytest.raises(ScenarioError, match="perturb.frame_drop"):
        load_scenario(text="perturb:\n  frame_drop: 1.5\n")


def test_every_perturbation_is_a_documented_scenario_field():
    import inspect

    source = inspect.getsource(PerturbParams)
    for name in PERTURB_FIELDS:
        kind = "str" if name == "sensor_profile" else "float"
        assert f"    {name}: {kind}" in source
        assert f'{name}: {kind} = ' in source and '"""' in source.split(f"    {name}: {kind}")[1][:120]


def test_a_sensor_profile_perturbation_lays_the_profile():
    from tacman_drake.frames import SENSOR_PROFILES

    assert parse_perturb("sensor_profile=digit,noise_mm=0.01") == {"sensor_profile": "digit",
                                                                     "noise_mm": 0.01}
    with pytest.raises(ValueError, match="sensor_profile: expected one of ideal, gelsight_mini, digit"):
        parse_perturb("sensor_profile=kinect")
    s, draws = _resolved(sensor_profile="digit")
    assert draws["sensor_profile"] == "digit" and s.sensor.period == pytest.approx(1 / 60)
    assert s.sensor.latency == pytest.approx(SENSOR_PROFILES["digit"].latency)
    two = load_scenario("drawer")
    two.sensor.profile = "gelsight_mini"
    with pytest.raises(ValueError, match="one sensor at a time"):
        apply_perturbations(with_perturbations(two, {"sensor_profile": "digit"}))


# -- in the physics -------------------------------------------------------------------------------

def _open_loop_markers(scenario, T=0.5):
    """markers_left at every 10 ms of an open-loop grasp (the command held at the start pose)."""
    station, ctx, sim = open_loop_station(scenario, scenario.grasp.force)
    out = []
    for k in range(1, int(round(T / 0.01)) + 1):
        sim.AdvanceTo(k * 0.01 + 1e-6)
        out.append(station.GetOutputPort("markers_left").Eval(ctx).copy())
    return np.array(out)


def test_latency_delays_every_frame_by_whole_periods():
    plain = _open_loop_markers(load_scenario("drawer"))
    late = load_scenario("drawer")
    late.sensor.latency = 0.02
    delayed = _open_loop_markers(late)
    np.testing.assert_array_equal(delayed[2:], plain[:-2])  # the same frames, two ticks late
    assert not np.array_equal(plain[5:], plain[4:-1])  # the grasp does change the frames


def test_frame_drop_repeats_frames_at_its_rate():
    s = load_scenario("drawer")
    s.sensor.frame_drop = 0.3
    frames = _open_loop_markers(s, T=1.0)
    repeated = np.mean([np.array_equal(a, b) for a, b in zip(frames[1:], frames[:-1])])
    assert 0.15 < repeated < 0.45  # 0.3 ± 3σ over 99 frames


def test_handle_push_gives_the_drawer_the_impulse_of_a_damped_mass():
    """Gripper open (no squeeze), a 10 N pull along the drawer axis from t = 0 for 0.2 s: the
    drawer (mass m, joint damping c) reaches v = F/c·(1 − e^(−c·t/m)) at the push's end."""
    s = load_scenario("drawer")
    s.grasp.clearance = 0.01  # well clear of the bar
    s.handle_push.force_W, s.handle_push.start_fraction, s.handle_push.duration = [-10.0, 0.0, 0.0], 0.0, 0.2
    station = MakeTacManStation(s)
    info = station_info(station)
    ctx = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(ctx, info.X_WG0)
    station.GetInputPort("grasp_force").FixValue(ctx, [0.0])
    plant = station.GetSubsystemByName("plant")
    sim = Simulator(station, ctx)
    sim.Initialize()
    sim.AdvanceTo(0.2)
    v = plant.GetVelocities(plant.GetMyContextFromRoot(ctx), info.object_instance)
    m = s.object.resolved_moving_mass + 0.05  # front + handle
    c = s.object.resolved_joint_damping
    t_on = 0.2 - 0.001  # the push starts at the first 1 kHz update after t = 0
    expected = 10.0 / c * (1 - math.exp(-c * t_on / m)) if c > 0 else 10.0 * t_on / m
    assert abs(v[0]) == pytest.approx(expected, rel=0.05)


def test_latency_is_unannounced_and_read_from_the_stamps():
    # perturb.latency_ms only delays the frames (no method is told): the stamp on the ports says
    # each frame's capture time, 50 ms (5 periods) before the frame is seen.
    s, _ = _resolved(latency_ms=50)
    assert s.sensor.latency == pytest.approx(0.05)
    assert "frame_latency" not in {f.name for f in dataclasses.fields(s.servo)}  # no method is told
    station, ctx, sim = open_loop_station(s)
    sim.AdvanceTo(0.3 + 1e-6)
    t_capture, seq = station.GetOutputPort("frame_stamp_left").Eval(ctx)
    assert t_capture == pytest.approx(0.25, abs=1e-9) and seq == 25


def test_servo_pairs_late_frames_with_the_pose_of_their_capture_time():
    """Frames 50 ms late, unannounced: the servo reads their age from the stamps, pairs each frame
    with the gripper pose it measured at the capture and opens prismatic_0 at almost the pace it does
    without latency (2.8 s; 2.85 s with it, the robust suite's `latency_50ms` record, to its 50 ms
    sample and the slip's last digit). Pairing them with the pose at arrival (what the servo did
    before frames were stamped) stopped it at 77 %."""
    from tacman_drake.evaluation import run_episode

    from doc_pages import records_by_scenario

    s, _ = _resolved("prismatic_0", latency_ms=50)
    late = run_episode(s, "servo", stop_on_success=True)
    want = records_by_scenario("eval_robust_servo_9f42000.jsonl", row="latency_50ms")["prismatic_0"]
    assert late["success"] and late["time_to_success_s"] == want["time_to_success_s"] == 2.85, late
    assert late["max_slip_mm"] == want["max_slip_mm"], late  # (the servo is as it was at 9f42000 here)


def test_cli_perturb_flag(capsys):
    import json

    from tacman_drake.cli import main

    assert main(["run", "drawer", "--perturb", "bogus=1", "--quiet"]) == 2
    assert "unknown perturbation 'bogus'" in capsys.readouterr().err
    assert main(["run", "drawer", "--method", "servo", "--perturb", "direction_deg=20,push_n=5",
                 "--simulation_time", "0.3", "--json", "--quiet"]) == 1
    record = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert record["perturbation"]["requested"] == {"direction_deg": 20.0, "push_n": 5.0}
    assert record["perturbation"]["push_time_s"] is None  # the drawer had not moved a quarter yet


def test_the_preplanned_model_is_turned_like_r():
    """direction_deg turns the pre-planned baseline's whole path about the initial grasp point by
    the rotation that turned r: its commanded displacement turns by that angle."""
    from tacman_drake.evaluation import run_episode

    def displacement(scenario):
        seen = {}

        def monitor(t, view):
            X = view.controller.GetOutputPort("X_WG_command").Eval(view.controller_context).translation()
            seen.setdefault(round(t, 2), X.copy())
        run_episode(scenario, "preplanned", simulation_time=1.4, monitor=monitor)
        return seen[1.4] - seen[0.0]

    base = load_scenario("drawer")
    straight = displacement(base)
    turned = displacement(with_perturbations(base, {"direction_deg": 20.0}))
    cos = straight @ turned / (np.linalg.norm(straight) * np.linalg.norm(turned))
    assert np.linalg.norm(straight) > 0.02  # it pulled 3 cm
    assert math.degrees(math.acos(np.clip(cos, -1, 1))) == pytest.approx(20.0, abs=0.5)
