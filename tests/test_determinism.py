"""Determinism (the same command twice gives the same records, in-process and in a pool), no
record lost or duplicated when ``eval`` is killed with SIGKILL mid-suite, and the controllers'
inputs pinned to what a real robot has (a future ground-truth leak fails here)."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tacman_drake.batch import suite
from tacman_drake.evaluation import build_episode_diagram
from tacman_drake.catalog import load_scenario

VOLATILE = ("wall_time_s", "rtf")  # how long it took, not what happened


def _strip(records):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in records]


PERTURB = {"direction_deg": 10.0, "noise_mm": 0.05, "dropout": 0.1, "push_n": 5.0}


def test_same_command_twice_gives_identical_records_with_one_and_two_workers(tmp_path):
    runs = []
    for k, workers in enumerate((1, 1, 2)):
        result = suite.run_suite("smoke", ["servo", "tacman"], workers=workers, out=tmp_path / f"{k}.jsonl",
                                 only="prismatic_0", simulation_time=1.5, perturb=PERTURB, progress=False)
        assert result.complete and result.errors == 0
        runs.append(_strip(result.records))
    assert runs[0] == runs[1] == runs[2]
    # The perturbation was drawn and applied (not silently ignored).
    draws = runs[0][0]["perturbation"]
    assert draws["requested"] == PERTURB and len(draws["direction_G"]) == 3


def _lines(path):
    if not path.exists():
        return []
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def test_sigkill_mid_suite_loses_and_duplicates_nothing(tmp_path):
    out = tmp_path / "eval.jsonl"
    cmd = [sys.executable, "-m", "tacman_drake.cli", "eval", "--suite", "smoke", "--methods", "servo",
           "--simulation_time", "0.4", "--workers", "2", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while len(_lines(out)) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, "the suite finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the parent and its pool, mid-suite
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    before = [r["key"] for r in _lines(out)]
    assert 2 <= len(before) < 6
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    after = _lines(out)
    keys = [r["key"] for r in after]
    expected = {s["key"] for s in suite.episodes("smoke", ["servo"], simulation_time=0.4)}
    assert len(keys) == len(set(keys)) == 6  # nothing duplicated
    assert set(keys) == expected  # nothing lost
    assert keys[: len(before)] == before  # the killed run's records kept as they were
    assert all("error" not in r for r in after)


TACTILE_INPUTS = {"markers_left", "markers_right", "X_GS_left", "X_GS_right", "X_WG_measured",
                  "frame_stamp_left", "frame_stamp_right"}  # a camera stamps its frames


@pytest.mark.parametrize("preprocess", [False, True])
@pytest.mark.parametrize("method", ["tacman", "servo"])
def test_the_tactile_controllers_read_only_what_the_robot_has(method, preprocess):
    scenario = load_scenario("drawer")
    scenario.preprocess.enabled = preprocess
    diagram, station, controller, _ = build_episode_diagram(scenario, method)
    names = {controller.get_input_port(i).get_name() for i in range(controller.num_input_ports())}
    assert names == TACTILE_INPUTS
    # Each is wired to the station output of the same name (through the pre-processing step for
    # the markers and stamps, which itself reads only those station outputs), and to nothing else.
    pre = diagram.GetSubsystemByName("tactile_preprocessor") if preprocess else None
    wired, pre_wired = {}, {}
    for (sys_in, i), (sys_out, j) in diagram.connection_map().items():
        if sys_in is controller:
            assert sys_out is (pre if preprocess and sys_out is pre else station)
            wired[controller.get_input_port(i).get_name()] = sys_out.get_output_port(j).get_name()
        if pre is not None and sys_in is pre:
            assert sys_out is station
            pre_wired[pre.get_input_port(i).get_name()] = station.get_output_port(j).get_name()
    assert wired == {n: n for n in TACTILE_INPUTS}
    if preprocess:
        assert pre_wired == {n: n for n in TACTILE_INPUTS if n.startswith(("markers", "frame_stamp"))}


def test_sigterm_ends_eval_like_ctrl_c_and_takes_the_pool_with_it(tmp_path):
    out = tmp_path / "eval.jsonl"
    cmd = [sys.executable, "-m", "tacman_drake.cli", "eval", "--suite", "smoke", "--methods", "servo",
           "--simulation_time", "0.4", "--workers", "2", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 240
        while len(_lines(out)) < 1 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, "the suite finished before it could be stopped"
        children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                                  text=True).stdout.split()
        assert children  # the pool's workers
        proc.send_signal(signal.SIGTERM)  # the parent only
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err[-1500:]
    assert "interrupted" in err and "rerun the same command to resume" in err
    def alive(pid):
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().split()[2] != "Z"  # a zombie has exited
        except FileNotFoundError:
            return False

    deadline = time.monotonic() + 15
    while any(alive(p) for p in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in children)  # no orphaned worker keeps computing
    keys = [r["key"] for r in _lines(out)]
    assert len(keys) == len(set(keys)) >= 1
