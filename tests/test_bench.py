"""`tacman-drake bench`'s measurements hold together (not how fast they are: that is the bench's)."""

import json

import pytest

from tacman_drake import cli


@pytest.fixture(scope="module")
def bench_lines():
    import io
    from contextlib import redirect_stdout

    out = io.StringIO()
    with redirect_stdout(out):
        code = cli.main(["bench", "drawer", "--method", "servo", "--json", "--calls", "20",
                         "--simulation_time", "1.0"])
    assert code == 0
    return [json.loads(line) for line in out.getvalue().splitlines()]


def test_bench_reports_sensor_episode_and_profile(bench_lines):
    sensor, episode = bench_lines
    assert sensor["bench"] == "sensor_read" and sensor["per_call_ms"] > 0 and sensor["calls"] == 100
    # the pybind part of a read: the left pad's one contact surface, fetched as read() fetches it
    # (its vertices are the grasp's polygon surface's, one per polygon corner: 178 on the drawer)
    assert sensor["surface_vertices"] == [178]
    assert 0 < sensor["surface_fetch_ms"] < sensor["per_call_ms"]
    assert episode["bench"] == "episode" and episode["method"] == "servo"
    assert episode["sim_time_s"] == pytest.approx(1.0)
    assert episode["rtf"] > 0 and episode["rtf_plant_only"] > 0
    # The recorder's own time is taken out of the episode's RTF (it is not the method's cost).
    assert 0 < episode["recorder_wall_s"] < episode["wall_time_s"]
    assert episode["rtf"] == pytest.approx(
        episode["sim_time_s"] / (episode["wall_time_s"] - episode["recorder_wall_s"]), rel=2e-3)
    assert episode["rtf"] > episode["rtf_with_recorder"]
    assert episode["sensing_overhead"] == pytest.approx(episode["rtf"] / episode["rtf_plant_only"], rel=0.01)
    # The plant-only run is given, at every update, what the station read from the servo in the
    # episode: it repeats the episode's physics bit for bit.
    assert episode["replay_state_error"] == 0.0
    prof = episode["profile"]
    # Two pads at 100 Hz, the servo and the differential IK at 100 Hz, over 1 s (+ initialization).
    assert 200 <= prof["sensor_calls"] <= 204
    assert 100 <= prof["controller_calls"] <= 102 and 100 <= prof["diff_ik_calls"] <= 102
    assert prof["plant_steps"] == pytest.approx(1.0 / 0.003, abs=1)
    shares = [prof[k] for k in ("plant_share", "sensor_share", "controller_share", "diff_ik_share",
                                "evaluator_share")]
    # Each share is rounded to 3 decimals: their sum is 1 within 5 × 0.0005.
    assert all(0 < x < 1 for x in shares) and sum(shares) == pytest.approx(1.0, abs=0.0025)
    assert prof["plant_ms_per_step"] > 0


def test_command_replay_gives_the_sample_of_each_instant():
    from pydrake.math import RigidTransform

    from tacman_drake.bench import CommandReplay

    times = [0.0, 0.15, 0.15000000000000002, 0.3]  # two instants 1 ulp apart, as the 3 and 10 ms grids give
    poses = [RigidTransform([float(k), 0.0, 0.0]) for k in range(4)]
    replay = CommandReplay(times, poses, [0.0, 1.0, 2.0, 3.0])
    context = replay.CreateDefaultContext()
    for t, k in ((0.0, 0), (0.1, 0), (0.15, 1), (0.15000000000000002, 2), (0.2, 2), (0.3, 3), (9.0, 3)):
        context.SetTime(t)
        assert replay.GetOutputPort("grasp_force").Eval(context)[0] == k
        assert replay.GetOutputPort("X_WG_command").Eval(context).translation()[0] == k
    with pytest.raises(ValueError, match="as many poses and forces as times"):
        CommandReplay(times, poses[:3], [0.0] * 4)
