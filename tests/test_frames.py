"""Frames as a camera delivers them (issue 18): the pure timing model and the robot side's
bookkeeping (tacman_drake.frames), the sensor's delivery through the station, and the tactile
methods' handling of repeated, late, older-stamped and missing frames and of a stream that stops.
"""

import json
import math
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from tacman_drake.catalog import load_scenario
from tacman_drake.controller import Stage, TacManController, TacManParams, Termination
from tacman_drake.frames import (SENSOR_PROFILES, FrameClock, PoseHistory, frame_fate, frames_in_flight,
                                 update_ticks)
from tacman_drake.perturb import apply_perturbations

from doc_pages import committed_records, page_text, table_cells
from tactile_inputs import GRASP_DONE, REST, X_GS, X_WG0, open_loop_station, pressed


# --- the pure model ----------------------------------------------------------------------------

def test_frame_fate_ideal_and_fixed_latency():
    for k in (0, 1, 7, 250):
        f = frame_fate(k, period=0.01)
        assert f.capture == pytest.approx(0.01 * k) and f.arrival == pytest.approx(0.01 * k) and not f.repeat
        f = frame_fate(k, period=0.04, latency=0.04)
        assert f.arrival - f.capture == pytest.approx(0.04)


def test_frame_fate_rates_match_their_probabilities():
    fates = [frame_fate(k, period=0.04, latency=0.04, jitter=0.005, drop=0.3, repeat=0.05, seed=3)
             for k in range(1, 4001)]
    dropped = np.mean([f.dropped for f in fates])
    repeated = np.mean([f.repeat for f in fates if not f.dropped])
    assert dropped == pytest.approx(0.3, abs=3 * math.sqrt(0.3 * 0.7 / 4000))
    assert repeated == pytest.approx(0.05, abs=3 * math.sqrt(0.05 * 0.95 / 2800))
    delay = np.array([f.arrival - f.capture for f in fates if not f.dropped])
    assert delay.mean() == pytest.approx(0.04, abs=3 * 0.005 / math.sqrt(delay.size))
    assert delay.std() == pytest.approx(0.005, rel=0.1)
    assert np.all(delay <= 0.04 + 4 * 0.005 + 1e-12) and np.all(delay >= 0)
    # reproducible, and the same frame has the same fate whatever else is asked
    assert frame_fate(17, period=0.04, latency=0.04, jitter=0.005, drop=0.3, seed=3) == fates[16].__class__(
        *[getattr(frame_fate(17, period=0.04, latency=0.04, jitter=0.005, drop=0.3, seed=3), a)
          for a in ("capture", "arrival", "repeat")])


def test_in_flight_bound_and_update_ticks():
    assert frames_in_flight(0.01, 0.0, 0.0) == 1
    assert frames_in_flight(0.04, 0.04, 0.005) == 3  # ceil((40 + 20) / 40) + 1
    assert update_ticks(0.01, 0.0, 0.0, 0.005) == 1
    assert update_ticks(0.01, 0.05, 0.0, 0.005) == 1  # arrivals on capture instants
    assert update_ticks(0.04, 0.04, 0.005, 0.005) == 8
    assert update_ticks(1 / 60, 0.025, 0.0, 0.005) == 4


def test_frame_clock_new_repeated_late_and_the_measured_period():
    c = FrameClock()
    assert c.observe([0.00, 0], 0.00)
    assert not c.observe([0.00, 0], 0.01)  # repeated: same stamp
    assert c.observe([0.08, 2], 0.12)  # frame 1 was dropped: a gap in the counter
    assert not c.observe([0.04, 1], 0.13)  # late: overtaken by frame 2, older stamp
    assert c.seq == 2 and c.t_capture == pytest.approx(0.08)
    assert c.period() == pytest.approx(0.04)  # from the stamps, not biased by the drop
    assert c.age(0.15) == pytest.approx(0.07)
    # stale: no new frame for 15 measured periods (0.6 s), at least 0.1 s
    assert c.stale(0.12 + 0.59, 15, 0.1) is None
    assert c.stale(0.12 + 0.60, 15, 0.1) == pytest.approx(0.60)
    with pytest.raises(ValueError, match="two finite numbers"):
        c.observe([math.nan, 3], 0.2)
    with pytest.raises(ValueError, match="two finite numbers"):
        c.observe([0.1, 3, 4], 0.2)


def test_pose_history_interpolates_and_is_exact_at_samples():
    from scipy.spatial.transform import Rotation

    h = PoseHistory(4)
    X = [np.eye(4) for _ in range(5)]
    for k in range(5):
        X[k][:3, :3] = Rotation.from_rotvec([0, 0, 0.1 * k]).as_matrix()
        X[k][:3, 3] = [0.01 * k, 0, 0]
        h.push(0.01 * k, X[k])
    assert np.array_equal(h.at(0.03), X[3])
    assert np.array_equal(h.at(0.0), X[1])  # the oldest kept (capacity 4): clamped
    mid = h.at(0.025)
    assert mid[0, 3] == pytest.approx(0.025)
    assert Rotation.from_matrix(mid[:3, :3]).as_rotvec()[2] == pytest.approx(0.25)
    assert np.array_equal(h.at(1.0), X[4])


# --- the sensor, through the station ---------------------------------------------------------

def _stamps(scenario, T, dt=0.005):
    """(t, [t_capture, seq]) on frame_stamp_left every dt for T s, the station open loop."""
    station, ctx, sim = open_loop_station(scenario)
    out = []
    for k in range(1, int(round(T / dt)) + 1):
        sim.AdvanceTo(k * dt + 1e-6)
        out.append((k * dt, station.GetOutputPort("frame_stamp_left").Eval(ctx).copy(),
                    station.GetOutputPort("markers_left").Eval(ctx).copy()))
    return out


def test_the_sensor_delivers_what_the_fates_say():
    s = load_scenario("drawer")
    s.sensor.period, s.sensor.latency, s.sensor.latency_jitter = 0.04, 0.04, 0.02
    s.sensor.frame_drop, s.sensor.frame_repeat, s.sensor.seed = 0.2, 0.1, 5
    s, _ = apply_perturbations(s)
    out = _stamps(s, 2.0)

    def fate(k):
        return frame_fate(k, period=0.04, latency=0.04, jitter=0.02, drop=0.2, repeat=0.1, seed=5, stream=0)

    # Replay the delivery by hand: at each instant the newest-arriving frame that is neither
    # dropped nor repeated is on the port.
    shown = 0
    for t, (t_cap, seq), _ in out:
        arrived = [k for k in range(1, 60) if not fate(k).dropped and fate(k).arrival <= t + 1e-9]
        if arrived:
            candidates = sorted(arrived, key=lambda k: (fate(k).arrival, k))
            real = [k for k in candidates if not fate(k).repeat]
            shown = real[-1] if real else 0
        assert seq == shown and t_cap == pytest.approx(0.04 * shown), t
    ks = range(1, 50)
    seen_drop = any(fate(k).dropped for k in ks)
    seen_repeat = any(fate(k).repeat and not fate(k).dropped for k in ks)
    seen_late = any(not fate(k).dropped and not fate(k + 1).dropped and fate(k).arrival > fate(k + 1).arrival
                    for k in ks)
    assert seen_drop and seen_repeat and seen_late  # the run exercised all three
    seqs = [int(s_[1]) for _, s_, _ in out]
    assert any(b < a for a, b in zip(seqs, seqs[1:]))  # a late frame put an older stamp on the port


def test_a_repeated_frame_keeps_its_stamp_and_its_markers():
    s = load_scenario("drawer")
    s.sensor.period, s.sensor.frame_repeat, s.sensor.seed = 0.02, 0.3, 1
    out = _stamps(s, 1.0, dt=0.02)
    for (_, a, ma), (_, b, mb) in zip(out, out[1:]):
        if b[1] == a[1]:
            assert b[0] == a[0] and np.array_equal(ma, mb)  # the same frame, stamp and all
        else:
            assert b[1] > a[1]  # no jitter: never late


def test_profiles_resolve_into_the_sensor_fields():
    s = load_scenario("drawer")
    s.sensor.profile = "gelsight_mini"
    s.sensor.noise_std = 3e-5
    r, draws = apply_perturbations(s)
    mini = SENSOR_PROFILES["gelsight_mini"]
    assert r.sensor.profile == "ideal" and draws["sensor_profile"] == "gelsight_mini"
    assert r.sensor.period == 0.04 and r.sensor.latency == pytest.approx(0.04)
    assert r.sensor.noise_std == pytest.approx(math.hypot(3e-5, mini.noise_std))
    assert r.sensor.frame_drop == pytest.approx(0.3) and r.sensor.frame_repeat == pytest.approx(0.05)
    assert apply_perturbations(r)[0] is r  # resolved resolves to itself
    s.sensor.period = 0.02
    with pytest.raises(ValueError, match="sensor.period=0.02 with sensor.profile=gelsight_mini"):
        s.validate()
    s.sensor.period, s.sensor.profile = 0.01, "gelsight_maxi"
    with pytest.raises(ValueError, match="sensor.profile must be one of ideal, gelsight_mini, digit"):
        s.validate()
    for name, prof in SENSOR_PROFILES.items():
        assert prof.sources and prof.period > 0, name


# --- the methods' side -------------------------------------------------------------------------

class StampRig:
    """TacManController with hand-fixed markers and stamps (period 20 ms)."""

    def __init__(self):
        self.c = TacManController(TacManParams(), grasp_force=16.0, ramp_time=0.2, settle_time=0.4)
        self.ctx = self.c.CreateDefaultContext()
        for side in ("left", "right"):
            self.c.GetInputPort(f"X_GS_{side}").FixValue(self.ctx, X_GS[side])
        self.c.GetInputPort("X_WG_measured").FixValue(self.ctx, X_WG0)
        self.set(REST, [0.0, 0])
        self.sim = Simulator(self.c, self.ctx)
        self.sim.Initialize()

    def set(self, markers, stamp, right=None):
        self.c.GetInputPort("markers_left").FixValue(self.ctx, np.asarray(markers).ravel())
        self.c.GetInputPort("markers_right").FixValue(self.ctx,
                                                      np.asarray(markers if right is None else right).ravel())
        for side in ("left", "right"):
            self.c.GetInputPort(f"frame_stamp_{side}").FixValue(self.ctx, np.asarray(stamp, float))

    def at(self, t):
        self.sim.AdvanceTo(t)
        return self

    def stage(self):
        return Stage(int(self.c.GetOutputPort("stage").Eval(self.ctx)[0]))

    def constraints(self):
        return self.c.GetOutputPort("constraints").Eval(self.ctx).copy()


def _cap(seq):
    """Capture time of frame ``seq`` on the sensor's clock: one frame every 20 ms."""
    return GRASP_DONE - 0.02 + 0.02 * (seq - 100)


def _executing():
    rig = StampRig()
    rig.set(pressed(), [_cap(99), 99])
    rig.at(GRASP_DONE - 0.01)
    rig.set(pressed(), [_cap(100), 100])
    rig.at(GRASP_DONE + 1e-6)
    assert rig.stage() == Stage.EXECUTE
    return rig


def test_repeated_and_older_frames_are_no_new_frame_for_tacman():
    rig = _executing()
    dN = rig.constraints()[0]
    # The same stamp with other markers (a driver repeating its stamp can't show new content):
    # not evaluated, so a value past the bound changes nothing.
    rig.set(pressed(1.3e-3), [_cap(100), 100])
    rig.at(GRASP_DONE + 0.04)
    assert rig.stage() == Stage.EXECUTE and rig.constraints()[0] == pytest.approx(dN)
    # An older stamp (a late frame overtaken by frame 100): ignored too.
    rig.set(pressed(1.3e-3), [_cap(98), 98])
    rig.at(GRASP_DONE + 0.08)
    assert rig.stage() == Stage.EXECUTE and rig.constraints()[0] == pytest.approx(dN)
    # The next sequence number (104: 101–103 dropped): evaluated, ΔN ≥ α·e_n stops the execution.
    rig.set(pressed(1.3e-3), [_cap(104), 104])
    rig.at(GRASP_DONE + 0.1)
    assert rig.stage() == Stage.RECOVER and rig.constraints()[0] == pytest.approx(1.3e-3)


def test_gaps_are_not_faults_but_a_stopped_stream_is_stale():
    rig = _executing()
    t = GRASP_DONE + 1e-6
    # New frames 80 ms apart, three of four frames dropped: never stale.
    seq = 100
    for _ in range(5):
        seq, t = seq + 4, t + 0.08
        rig.set(pressed(), [_cap(seq), seq])
        rig.at(t)
        assert rig.stage() == Stage.EXECUTE
    # The measured period is 20 ms (from the stamps): stale after 15 · 20 ms = 0.3 s without a
    # new sequence number; the last one was seen at the first tick after t - 0.08, t - 0.06.
    rig.at(t + 0.22)
    assert rig.stage() == Stage.EXECUTE
    rig.at(t + 0.26)
    assert rig.stage() == Stage.FAULT
    assert Termination(int(rig.c.GetOutputPort("termination").Eval(rig.ctx)[0])) == Termination.SENSOR_STALE
    assert "no new frame" in rig.c.fault_message(rig.ctx)


def test_a_non_finite_stamp_faults_and_holds():
    rig = _executing()
    X = RigidTransformCopy(rig)
    rig.set(pressed(), [math.nan, 101])
    rig.at(GRASP_DONE + 0.1)
    assert rig.stage() == Stage.FAULT and "frame stamp" in rig.c.fault_message(rig.ctx)
    assert np.allclose(RigidTransformCopy(rig), X, atol=5e-3)


def RigidTransformCopy(rig):
    return rig.c.GetOutputPort("X_WG_command").Eval(rig.ctx).GetAsMatrix4().copy()


# --- closed loop through a camera ---------------------------------------------------------------

def _run(name, method, **sensor):
    from tacman_drake.evaluation import run_episode

    s = load_scenario(name)
    for key, value in sensor.items():
        setattr(s.sensor, key, value)
    return run_episode(s, method, stop_on_success=True)


def test_the_servo_opens_the_door_through_a_gelsight_mini():
    # docs/robustness.md's sensor table: 3.85 s and 0.85 mm through gelsight_mini against 3.3 s
    # ideal — within 1.5× (issue 18's done-when); deterministic, pinned to one 50 ms evaluation
    # sample.
    time, slip = _quoted(table_cells("robustness.md", "`gelsight_mini`")[4])
    assert (time, slip) == (3.85, 0.85)
    r = _run("cabinet_left", "servo", profile="gelsight_mini")
    assert r["success"] and r["time_to_success_s"] == pytest.approx(time, abs=0.025), r
    assert r["max_slip_mm"] == pytest.approx(slip, abs=0.005), r
    assert r["time_to_success_s"] <= 1.5 * 3.3 and r["max_slip_mm"] <= 1.0


_SENSOR_ROWS = {  # docs/robustness.md's sensor table: row label → the sensor fields it sets
    "25 Hz, 40 ms late": dict(period=0.04, latency=0.04),
    "25 Hz, 40 ms, ζ = 0.05 mm, 20 % repeated": dict(period=0.04, latency=0.04, noise_std=5e-5,
                                                     frame_repeat=0.2),
    "`digit`": dict(profile="digit"),
}


_TABLE_ROWS = {  # the sensor table's rows: label → the sweep cell that made them
    "`ideal`": {"sensor.profile": "ideal"},
    "25 Hz, 40 ms late": {"sensor.period": 0.04, "sensor.latency": 0.04},
    "25 Hz, 40 ms, ζ = 0.05 mm, 20 % repeated": {"sensor.period": 0.04, "sensor.latency": 0.04,
                                                 "sensor.noise_std": 5e-5, "sensor.frame_repeat": 0.2},
    "`gelsight_mini`": {"sensor.profile": "gelsight_mini"},
    "`digit`": {"sensor.profile": "digit"},
}


def test_every_cell_of_the_sensor_table_is_its_committed_record():
    # docs/robustness.md's sensor table, cell by cell, from docs/results/sensor_table.jsonl (the
    # sweeps the page shows): time to success to its quoted digits, slip to its 0.01 mm. (The
    # servo's drawer column was once quoted from before the first-pull ramp: 0.05–0.15 s short.)
    records = {(r["scenario"], r["method"], json.dumps(r["cell"], sort_keys=True)): r
               for r in committed_records("sensor_table.jsonl")}
    assert len(records) == 20
    columns = [("drawer", "tacman"), ("drawer", "servo"), ("cabinet_left", "tacman"),
               ("cabinet_left", "servo")]
    for label, cell in _TABLE_ROWS.items():
        cells = table_cells("robustness.md", label)[1:]
        for (scenario, method), text in zip(columns, cells, strict=True):
            r = records[(scenario, method, json.dumps(cell, sort_keys=True))]
            time, slip = _quoted(text)
            assert r["success"] and r["time_to_success_s"] == time, (label, scenario, method, r)
            assert round(r["max_slip_mm"], 2) == slip, (label, scenario, method, r)


def _quoted(text: str):
    """(time s, slip mm) of a cell or phrase "T s, S mm" / "T s with S mm"."""
    m = re.search(r"([0-9.]+) s(?:,| with) ([0-9.]+) mm", text)
    assert m, f"no 'T s, S mm' in {text!r}"
    return float(m.group(1)), float(m.group(2))


@pytest.mark.parametrize("label", sorted(_SENSOR_ROWS))
def test_the_servo_door_through_each_sensor_of_the_table(label):
    # The servo's left-door column of docs/robustness.md's sensor table, run as the page says:
    # deterministic, so to the evaluator's 50 ms sample and the slip's last quoted digit.
    time, slip = _quoted(table_cells("robustness.md", label)[4])
    r = _run("cabinet_left", "servo", **_SENSOR_ROWS[label])
    assert r["success"] and r["time_to_success_s"] == pytest.approx(time, abs=0.025), r
    assert r["max_slip_mm"] == pytest.approx(slip, abs=0.005), r


def test_the_servo_door_at_25_hz_without_latency():
    # docs/robustness.md: "At 25 Hz with no latency the left door now opens in 4.2 s with 0.67 mm".
    text = page_text("robustness.md")
    m = re.search(r"At 25 Hz with no latency the left door now opens in ([0-9.]+ s with [0-9.]+ mm)", text)
    assert m, "docs/robustness.md should quote the 25 Hz door"
    time, slip = _quoted(m.group(1))
    r = _run("cabinet_left", "servo", period=0.04)
    assert r["success"] and r["time_to_success_s"] == pytest.approx(time, abs=0.025), r
    assert r["max_slip_mm"] == pytest.approx(slip, abs=0.005), r


def test_the_servo_bottom_door_and_microwave_through_a_gelsight_mini():
    # docs/robustness.md: "Through `gelsight_mini` the bottom door takes T s against … (slip S mm)
    # and the microwave T s against … (S mm)".
    text = page_text("robustness.md")
    m = re.search(r"Through `gelsight_mini` the bottom door takes ([0-9.]+) s against [0-9.]+ s "
                  r"\(slip ([0-9.]+) mm\) and the microwave ([0-9.]+) s against [0-9.]+ s \(([0-9.]+) mm\)",
                  text)
    assert m, "docs/robustness.md should quote the bottom door and the microwave through gelsight_mini"
    for name, (time, slip) in (("cabinet_bottom", m.group(1, 2)), ("microwave", m.group(3, 4))):
        r = _run(name, "servo", profile="gelsight_mini")
        assert r["success"] and r["time_to_success_s"] == pytest.approx(float(time), abs=0.025), r
        assert r["max_slip_mm"] == pytest.approx(float(slip), abs=0.005), r


def test_tacman_through_repeated_late_noisy_frames_is_as_fast_as_ideal_on_the_drawer():
    # 25 Hz, 40 ms late, ζ = 0.05 mm, 20 % of the frames repeated: on 02b44c7 it ended
    # sensor_stale at 6 %; now 13.25 s, as on the ideal sensor (README table).
    r = _run("drawer", "tacman", period=0.04, latency=0.04, noise_std=5e-5, frame_repeat=0.2)
    assert r["success"] and r["time_to_success_s"] == pytest.approx(13.25, abs=0.05), r
    assert r["termination"] == "success" and r["max_slip_mm"] < 0.15
