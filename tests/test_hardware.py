"""The LCM hardware boundary: messages encode and decode what the ports carry (lost markers as
NaN), URLs stay on the loopback, the hub relays, and the station and a method in two processes
over tcpq://127.0.0.1 open the drawer."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform, RollPitchYaw

from tacman_drake.hardware import (CHANNEL_COMMAND, GripperCommandDecoder, check_url, decode_tactile,
                                   encode_tactile)
from tacman_drake.lcmtypes.tacman_lcm import gripper_command, tactile_frame


def test_tactile_frame_round_trip_with_lost_markers():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(49, 3)) * 1e-3
    p[[3, 17]] = np.nan
    X = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.01, -0.02, 0.03])
    msg = tactile_frame.decode(encode_tactile(1.25, p, X).encode())
    assert msg.utime == 1250000 and msg.num_markers == 49 and sum(msg.valid) == 47
    q, X2 = decode_tactile(msg, 49)
    np.testing.assert_array_equal(np.isnan(q), np.isnan(p))
    np.testing.assert_allclose(q[~np.isnan(p)], p[~np.isnan(p)])
    np.testing.assert_allclose(X2.GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-12)


def test_an_empty_or_mis_sized_frame_reads_all_nan():
    q, X = decode_tactile(tactile_frame(), 49)
    assert np.all(np.isnan(q)) and np.all(np.isnan(X.translation()))
    q, _ = decode_tactile(encode_tactile(0.0, np.zeros((48, 3)), RigidTransform()), 49)
    assert np.all(np.isnan(q))


def test_command_decoder_holds_before_the_first_command_and_on_garbage():
    X_hold = RigidTransform([0.5, 0.0, 0.3])
    dec = GripperCommandDecoder(X_hold)
    ctx = dec.CreateDefaultContext()
    dec.get_input_port().FixValue(ctx, gripper_command())
    assert np.allclose(dec.GetOutputPort("X_WG_command").Eval(ctx).GetAsMatrix4(), X_hold.GetAsMatrix4())
    assert dec.GetOutputPort("grasp_force").Eval(ctx)[0] == 0.0
    bad = gripper_command()
    bad.utime, bad.p_WG, bad.quaternion_WG, bad.grasp_force = 5, [np.nan, 0, 0], [1, 0, 0, 0], 16.0
    dec.get_input_port().FixValue(ctx, bad)
    assert np.allclose(dec.GetOutputPort("X_WG_command").Eval(ctx).GetAsMatrix4(), X_hold.GetAsMatrix4())
    good = gripper_command()
    good.utime, good.p_WG, good.quaternion_WG, good.grasp_force = 5, [0.6, 0.1, 0.2], [0, 0, 0, 2.0], 16.0
    dec.get_input_port().FixValue(ctx, good)
    X = dec.GetOutputPort("X_WG_command").Eval(ctx)
    np.testing.assert_allclose(X.translation(), [0.6, 0.1, 0.2])
    np.testing.assert_allclose(X.rotation().matrix(), np.diag([-1.0, -1.0, 1.0]), atol=1e-12)  # normalised
    assert dec.GetOutputPort("grasp_force").Eval(ctx)[0] == 16.0


@pytest.mark.parametrize("url", ["memq://", "tcpq://127.0.0.1:7700", "udpm://127.0.0.1:7667"])
def test_loopback_urls_pass(url):
    assert check_url(url) == url


@pytest.mark.parametrize("url", ["udpm://239.255.76.67:7667", "tcpq://10.0.0.5:7700", "tcpq://127.0.0.1", ""])
def test_other_urls_are_refused(url):
    with pytest.raises(ValueError, match="loopback"):
        check_url(url)


@pytest.fixture
def hub_url():
    """`tacman-drake lcm-hub --port 0` in its own process (a DrakeLcm connecting to a hub thread of
    the same process would wait on the GIL the hub needs); yields its tcpq URL."""
    proc = subprocess.Popen([sys.executable, "-m", "tacman_drake.cli", "lcm-hub", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("LCM hub on tcpq://127.0.0.1:"), line + proc.stderr.read()
        yield line.split()[3]
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_hub_relays_between_two_drake_lcm_clients(hub_url):
    a, b = DrakeLcm(hub_url), DrakeLcm(hub_url)
    got = []
    b.Subscribe(CHANNEL_COMMAND, lambda data: got.append(gripper_command.decode(data).grasp_force))
    msg = gripper_command()
    msg.grasp_force = 12.5
    deadline = time.monotonic() + 10
    while not got and time.monotonic() < deadline:  # the subscription reaches the hub first
        a.Publish(CHANNEL_COMMAND, msg.encode())
        b.HandleSubscriptions(50)
    assert got and got[0] == 12.5


def test_station_and_servo_in_two_processes_open_the_drawer_over_tcpq(hub_url):
    """`tacman-drake station --lcm` and `tacman-drake control --lcm` as separate processes,
    through a loopback tcpq hub (a third process), in lockstep: the drawer opens (ground truth
    from the station)."""
    cli = [sys.executable, "-m", "tacman_drake.cli"]
    station = subprocess.Popen(cli + ["station", "drawer", "--lcm", hub_url, "--simulation_time", "8",
                                      "--stop_on_success", "--lockstep", "--realtime_rate", "0",
                                      "--quiet", "--wait", "60"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    control = subprocess.Popen(cli + ["control", "drawer", "--method", "servo", "--lcm", hub_url,
                                      "--simulation_time", "10", "--wait", "5"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = station.communicate(timeout=300)
        assert station.returncode == 0, err[-2000:]
        record = json.loads(out.splitlines()[-1])
        c_out, c_err = control.communicate(timeout=60)
    finally:
        for p in (station, control):
            if p.poll() is None:
                p.kill()
    assert record["success"] and record["time_to_success_s"] < 8.0
    ctrl = json.loads(c_out.splitlines()[-1])
    assert ctrl["stage"] == "execute" and ctrl["termination"] == "running"  # it was pulling when the station ended
    assert ctrl["ended"].startswith("no gripper state")


def test_generated_message_code_is_what_lcm_gen_writes(tmp_path):
    """tacman_drake/lcmtypes/tacman_lcm/ is lcm-gen's output for tacman_lcm.lcm, unedited."""
    import shutil
    from pathlib import Path

    lcm_gen = Path(sys.executable).parent / "lcm-gen"
    if not lcm_gen.exists():
        lcm_gen = shutil.which("lcm-gen")
    assert lcm_gen, "lcm-gen (pip install lcm) is part of the test dependencies"
    root = Path(__file__).resolve().parents[1] / "tacman_drake" / "lcmtypes"
    subprocess.run([str(lcm_gen), "--python", "--ppath", str(tmp_path), str(root / "tacman_lcm.lcm")], check=True)
    for f in sorted((root / "tacman_lcm").glob("*.py")):
        assert (tmp_path / "tacman_lcm" / f.name).read_text() == f.read_text(), f.name
