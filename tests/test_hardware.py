"""The LCM hardware boundary: messages encode and decode what the ports carry (lost markers as
NaN, the frame stamp to 1 µs), URLs stay on the loopback, the hub relays, and the station and a
method in two processes over tcpq://127.0.0.1 open the drawer on increasing frame numbers."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform, RollPitchYaw

from tacman_drake.tactile import TACTILE_INPUTS
from tacman_drake.frames import STAMP_SIZE
from tacman_drake.hardware import (CHANNEL_COMMAND, NO_FRAME_STAMP, GripperCommandDecoder,
                                   TactileFrameDecoder, TactileFrameEncoder, check_url, decode_tactile,
                                   encode_tactile)
from tacman_drake.lcmtypes.tacman_lcm import gripper_command, tactile_frame


def test_tactile_frame_round_trip_with_lost_markers():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(49, 3)) * 1e-3
    p[[3, 17]] = np.nan
    X = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.01, -0.02, 0.03])
    msg = tactile_frame.decode(encode_tactile(1.25, p, X, [1.21, 121]).encode())
    assert msg.utime == 1250000 and msg.num_markers == 49 and sum(msg.valid) == 47
    q, X2, _ = decode_tactile(msg, 49)
    np.testing.assert_array_equal(np.isnan(q), np.isnan(p))
    np.testing.assert_allclose(q[~np.isnan(p)], p[~np.isnan(p)])
    np.testing.assert_allclose(X2.GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-12)


def test_the_frame_stamp_round_trips_to_the_microsecond():
    msg = encode_tactile(1.3, np.zeros((49, 3)), RigidTransform(), [1.234567, 31])
    msg = tactile_frame.decode(msg.encode())
    assert (msg.utime, msg.capture_utime, msg.sequence) == (1300000, 1234567, 31)
    _, _, stamp = decode_tactile(msg, 49)
    assert stamp.shape == (STAMP_SIZE,)
    assert abs(stamp[0] - 1.234567) <= 1e-6 and stamp[1] == 31.0
    # Rounded, not truncated, to the µs; a large sequence number survives the int64 exactly.
    _, _, stamp = decode_tactile(tactile_frame.decode(encode_tactile(
        0.0, np.zeros((49, 3)), RigidTransform(), [2.0000004, 2**40 + 1]).encode()), 49)
    assert stamp[0] == 2.0 and stamp[1] == 2.0**40 + 1


@pytest.mark.parametrize("stamp", [[np.nan, 3], [1.0, np.inf], [1.0, 2.5]])
def test_a_bad_stamp_is_not_encoded(stamp):
    with pytest.raises(ValueError, match="frame stamp"):
        encode_tactile(1.0, np.zeros((49, 3)), RigidTransform(), stamp)


def test_an_empty_or_mis_sized_frame_reads_all_nan_and_no_frame():
    q, X, stamp = decode_tactile(tactile_frame(), 49)
    assert np.all(np.isnan(q)) and np.all(np.isnan(X.translation()))
    np.testing.assert_array_equal(stamp, [0.0, -1.0])
    assert tuple(stamp) == NO_FRAME_STAMP
    q, _, stamp = decode_tactile(encode_tactile(0.0, np.zeros((48, 3)), RigidTransform(), [0.0, 7]), 49)
    assert np.all(np.isnan(q)) and tuple(stamp) == NO_FRAME_STAMP


def test_encoder_and_decoder_systems_pass_the_stamp_through_exactly():
    """TactileFrameEncoder → TactileFrameDecoder in one diagram (through the message's bytes, as
    LCM carries it): markers, X_GS and the stamp come out as they went in; before any message
    the decoder's stamp is [0, -1], which a controller takes as no frame."""
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    class Wire(LeafSystem):  # encode() / decode(), as the publisher and subscriber do
        def __init__(self):
            super().__init__()
            self.DeclareAbstractInputPort("in", AbstractValue.Make(tactile_frame()))
            self.DeclareAbstractOutputPort("out", lambda: AbstractValue.Make(tactile_frame()),
                                           lambda c, o: o.set_value(tactile_frame.decode(
                                               self.get_input_port().Eval(c).encode())))

    n = 9
    builder = DiagramBuilder()
    enc = builder.AddSystem(TactileFrameEncoder(n))
    wire = builder.AddSystem(Wire())
    dec = builder.AddSystem(TactileFrameDecoder(n))
    builder.Connect(enc.GetOutputPort("message"), wire.get_input_port())
    builder.Connect(wire.get_output_port(), dec.GetInputPort("message"))
    for name in ("markers", "X_GS", "frame_stamp"):
        builder.ExportInput(enc.GetInputPort(name), name)
        builder.ExportOutput(dec.GetOutputPort(name), name)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    rng = np.random.default_rng(1)
    p = rng.normal(size=(n, 3)) * 1e-3
    p[4] = np.nan
    X = RigidTransform(RollPitchYaw(0.0, 0.1, -0.2), [0.0, 0.015, 0.0])
    diagram.GetInputPort("markers").FixValue(ctx, p.ravel())
    diagram.GetInputPort("X_GS").FixValue(ctx, X)
    for t, stamp in [(0.0, [0.0, 0.0]), (0.05, [0.04, 1.0]), (0.06, [0.04, 1.0]), (1.234567, [1.19, 29.0]),
                     (2.5, [2.46, 61.0])]:
        ctx.SetTime(t)
        diagram.GetInputPort("frame_stamp").FixValue(ctx, stamp)
        assert enc.GetOutputPort("message").Eval(enc.GetMyContextFromRoot(ctx)).utime == round(1e6 * t)
        out = diagram.GetOutputPort("frame_stamp").Eval(ctx)
        np.testing.assert_array_equal(out, stamp)  # these capture times are whole µs: exact
        q = diagram.GetOutputPort("markers").Eval(ctx).reshape(n, 3)
        np.testing.assert_array_equal(q, p)  # NaN where NaN went in (numpy: NaNs compare equal here)
        np.testing.assert_allclose(diagram.GetOutputPort("X_GS").Eval(ctx).GetAsMatrix4(), X.GetAsMatrix4(),
                                   atol=1e-12)
    alone = TactileFrameDecoder(n)
    actx = alone.CreateDefaultContext()
    alone.get_input_port().FixValue(actx, tactile_frame())
    np.testing.assert_array_equal(alone.GetOutputPort("frame_stamp").Eval(actx), NO_FRAME_STAMP)


def test_the_lcm_diagrams_wire_the_stamps():
    """MakeLcmController feeds every tactile input of the method, the stamps included, from the
    decoders; MakeLcmStation feeds the encoders the station's ``frame_stamp_*`` (memq://: no
    network)."""
    from tacman_drake.catalog import load_scenario
    from tacman_drake.evaluation import make_method
    from tacman_drake.hardware import MakeLcmController, MakeLcmStation

    lcm = DrakeLcm("memq://")
    scenario = load_scenario("drawer")
    n = scenario.gel.marker_rows * scenario.gel.marker_cols
    servo = make_method(scenario, "servo", RigidTransform())
    diagram = MakeLcmController(servo, n, lcm)
    ctx = diagram.CreateDefaultContext()
    sctx = servo.GetMyContextFromRoot(ctx)
    for name in TACTILE_INPUTS:
        assert servo.GetInputPort(name).HasValue(sctx), name
    for side in ("left", "right"):
        np.testing.assert_array_equal(servo.GetInputPort(f"frame_stamp_{side}").Eval(sctx), NO_FRAME_STAMP)
    station_diagram, station, _ = MakeLcmStation(scenario, lcm)
    ctx = station_diagram.CreateDefaultContext()
    for side in ("left", "right"):
        enc = station_diagram.GetSubsystemByName(f"tactile_{side}_encoder")
        ectx = enc.GetMyContextFromRoot(ctx)
        assert enc.GetInputPort("frame_stamp").HasValue(ectx)
        np.testing.assert_array_equal(enc.GetInputPort("frame_stamp").Eval(ectx),
                                      station.GetOutputPort(f"frame_stamp_{side}").Eval(
                                          station.GetMyContextFromRoot(ctx)))


def test_the_lcm_controller_runs_the_preprocessing_step_on_the_robots_side():
    """With a preprocessor, the decoded markers and stamps reach the method through it: a frame
    published on the tactile channels comes out of the preprocessor with its stamp (memq://)."""
    from pydrake.systems.analysis import Simulator

    from tacman_drake.catalog import load_scenario
    from tacman_drake.evaluation import make_method
    from tacman_drake.hardware import CHANNEL_TACTILE, MakeLcmController
    from tacman_drake.preprocess import make_preprocessor

    lcm = DrakeLcm("memq://")
    scenario = load_scenario("drawer", overlays={"preprocess.enabled": True, "preprocess.shear_smoothing": 1,
                                                 "preprocess.static_average.window": 20})
    n = scenario.gel.marker_rows * scenario.gel.marker_cols
    tac = make_method(scenario, "tacman", RigidTransform())
    pre = make_preprocessor(scenario)
    diagram = MakeLcmController(tac, n, lcm, preprocessor=pre)
    assert diagram.GetSubsystemByName("tactile_preprocessor") is pre
    sim = Simulator(diagram)
    sim.Initialize()
    tctx = tac.GetMyContextFromRoot(sim.get_context())
    for side in ("left", "right"):
        np.testing.assert_array_equal(tac.GetInputPort(f"frame_stamp_{side}").Eval(tctx), NO_FRAME_STAMP)
    p = scenario.gel.marker_positions() + np.array([0.0, 1e-4, 0.0])  # a uniform shear: smoothing keeps it
    for side in ("left", "right"):
        lcm.Publish(CHANNEL_TACTILE[side], encode_tactile(0.25, p, RigidTransform(), [0.25, 7]).encode())
    sim.AdvanceTo(0.05)
    for side in ("left", "right"):
        np.testing.assert_array_equal(tac.GetInputPort(f"frame_stamp_{side}").Eval(tctx), [0.25, 7])
        markers = tac.GetInputPort(f"markers_{side}").Eval(tctx).reshape(n, 3)
        np.testing.assert_allclose(markers, p, atol=1e-15)
        pctx = pre.GetMyContextFromRoot(sim.get_context())
        assert pre.GetOutputPort(f"frame_stamp_{side}").Eval(pctx)[1] == 7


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
    # it was pulling when the station ended
    assert ctrl["stage"] == "execute" and ctrl["termination"] == "running"
    assert ctrl["ended"].startswith("no gripper state")
    for side in ("left", "right"):  # the method saw the frames' sequence numbers climb, in order
        f = ctrl["frames"][side]
        assert f["first"] >= 0 and f["last"] > f["first"] + 100 and f["new"] > 100 and f["behind"] == 0, f


def test_generated_message_code_is_what_lcm_gen_writes(tmp_path):
    """tacman_drake/lcmtypes/tacman_lcm/ is lcm-gen's output for tacman_lcm.lcm, unedited."""
    import shutil
    from pathlib import Path

    lcm_gen = Path(sys.executable).parent / "lcm-gen"
    if not lcm_gen.exists():
        lcm_gen = shutil.which("lcm-gen")
    assert lcm_gen, "lcm-gen (pip install lcm) is part of the test dependencies"
    root = Path(__file__).resolve().parents[1] / "tacman_drake" / "lcmtypes"
    subprocess.run([str(lcm_gen), "--python", "--ppath", str(tmp_path), str(root / "tacman_lcm.lcm")],
                   check=True)
    for f in sorted((root / "tacman_lcm").glob("*.py")):
        assert (tmp_path / "tacman_lcm" / f.name).read_text() == f.read_text(), f.name
