"""tests/wheel_check.py, the parser behind ``make wheel-check``: what passes, what must fail.

The records are shaped like ``tacman-drake run --json`` output (tacman_drake.evaluation); the
script itself is run as ``make wheel-check`` runs it, in both its stdin and its command modes.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tacman_drake.schema import Termination

from scripts import load_script

SCRIPT = Path(__file__).resolve().with_name("wheel_check.py")
wheel_check = load_script(SCRIPT, "wheel_check")

GOOD = {"scenario": "drawer", "method": "tacman", "seed": 0, "success": False, "sr_w": 0.0,
        "progress": 0.0002, "target": 0.2, "joint_type": "prismatic", "unit": "m",
        "sim_time_s": 1.0, "wall_time_s": 9.1, "rtf": 0.11, "time_to_success_s": None,
        "termination": "timeout", "cycles": 0, "time_step": 0.003, "command_finite": True}

TRACEBACK = """Traceback (most recent call last):
  File "/venv/bin/tacman-drake", line 8, in <module>
    sys.exit(main())
ModuleNotFoundError: No module named 'tacman_drake.models'
"""


def _out(record, before="tacman-drake: drawer/tacman\n"):
    return before + json.dumps(record) + "\n"


def _run(stdin, *args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], input=stdin, capture_output=True,
                          text=True, timeout=60)


def test_a_good_record_passes():
    assert wheel_check.check_output(_out(GOOD), 1, scenario="drawer", method="tacman") == GOOD
    ok = dict(GOOD, success=True, termination="success", sr_w=1.0)
    assert wheel_check.check_output(_out(ok), 0)["success"] is True
    r = _run(_out(GOOD), "--status", "1", "--scenario", "drawer", "--method", "tacman")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[0]) == GOOD  # the record is echoed, then the summary
    assert "wheel_check: ok: drawer/tacman: 1.0 s simulated, termination timeout" in r.stdout


@pytest.mark.parametrize("stdout", [TRACEBACK, "", "\n\n", _out(GOOD) + TRACEBACK,
                                    _out(GOOD)[:-10] + "\n", "[1, 2]\n"])
def test_no_parseable_record_fails(stdout):
    with pytest.raises(wheel_check.WheelCheckError, match="stdout"):
        wheel_check.check_output(stdout, 1)
    r = _run(stdout, "--status", "1")
    assert r.returncode == 1 and "wheel_check: FAIL" in r.stderr


@pytest.mark.parametrize("change, match", [
    (dict(sim_time_s=0.0), "sim_time_s"),
    (dict(sim_time_s=0), "sim_time_s"),
    (dict(sim_time_s=-1.0), "sim_time_s"),
    (dict(sim_time_s=None), "sim_time_s"),
    (dict(sim_time_s="1.0"), "sim_time_s"),
    (dict(sim_time_s=True), "sim_time_s"),
    (dict(termination=None), "termination"),
    (dict(termination=""), "termination"),
    (dict(termination="exploded"), "unknown termination"),
    (dict(termination="running"), "unknown termination"),
    (dict(termination="simulator_error", error="RuntimeError: SAP did not converge"), "error record"),
    (dict(termination="controller_error"), "error record"),
    (dict(termination="nonfinite_state"), "error record"),
    (dict(error="RuntimeError: boom"), "error record"),
    (dict(scenario=None), "scenario"),
    (dict(method=""), "method"),
    (dict(success=None), "success"),
])
def test_a_bad_record_fails(change, match):
    record = dict(GOOD, **change)
    with pytest.raises(wheel_check.WheelCheckError, match=match):
        wheel_check.check_output(_out(record), 1)


@pytest.mark.parametrize("key", ["termination", "sim_time_s", "scenario", "method", "success"])
def test_a_missing_field_fails(key):
    record = {k: v for k, v in GOOD.items() if k != key}
    with pytest.raises(wheel_check.WheelCheckError, match=key):
        wheel_check.check_output(_out(record), 1)
    r = _run(_out(record), "--status", "1")
    assert r.returncode == 1 and key in r.stderr


def test_sim_time_must_be_finite():
    # json.dumps writes NaN / Infinity, and json.loads reads them back
    for t in (float("nan"), float("inf")):
        with pytest.raises(wheel_check.WheelCheckError, match="sim_time_s"):
            wheel_check.check_output(_out(dict(GOOD, sim_time_s=t)), 1)


@pytest.mark.parametrize("status, record, match", [
    (2, GOOD, "exit status 2"),  # tacman-drake: error: ... (bad scenario or parameters)
    (-11, GOOD, "exit status -11"),  # killed by a signal
    (0, GOOD, "success False"),  # exit 0 but the episode failed
    (1, dict(GOOD, success=True, termination="success"), "success True"),
])
def test_exit_status_must_match_the_record(status, record, match):
    with pytest.raises(wheel_check.WheelCheckError, match=match):
        wheel_check.check_output(_out(record), status)


def test_expected_scenario_and_method():
    with pytest.raises(wheel_check.WheelCheckError, match="expected 'drawer'"):
        wheel_check.check_output(_out(dict(GOOD, scenario="vise")), 1, scenario="drawer")
    with pytest.raises(wheel_check.WheelCheckError, match="method is 'tacman', expected 'servo'"):
        wheel_check.check_output(_out(GOOD), 1, method="servo")


def test_command_mode_uses_the_commands_stdout_and_status():
    emit = f"import json, sys; print('progress'); print(json.dumps({GOOD!r})); sys.exit(%d)"
    r = _run("", "--scenario", "drawer", "--", sys.executable, "-c", emit % 1)
    assert r.returncode == 0, r.stderr
    r = _run("", "--", sys.executable, "-c", emit % 0)  # exit 0 with success false
    assert r.returncode == 1 and "success False" in r.stderr
    # an uncaught exception: Python exits with 1, the episode-failed status, but prints no record
    r = _run("", "--", sys.executable, "-c", "print('starting'); raise RuntimeError('boom')")
    assert r.returncode == 1 and "not JSON" in r.stderr
    r = _run("", "--", str(SCRIPT.with_name("no-such-command")))
    assert r.returncode == 1 and "cannot run" in r.stderr


def test_known_terminations_follow_the_schema():
    # every Termination but RUNNING (code 0 is reported as success / timeout / completed)
    names = {t.name.lower() for t in Termination if t is not Termination.RUNNING}
    assert wheel_check.KNOWN_TERMINATIONS == names | {"success", "timeout", "completed"}
    assert not wheel_check.KNOWN_TERMINATIONS & wheel_check.ERROR_TERMINATIONS


def test_make_wheel_check_runs_the_episode_through_the_parser():
    makefile = (SCRIPT.parents[1] / "Makefile").read_text()
    recipe = makefile.split("\nwheel-check:", 1)[1].split("\n\n", 1)[0]
    assert "tests/wheel_check.py" in recipe and "tacman-drake run drawer" in recipe
    assert recipe.index("tests/wheel_check.py") < recipe.index("tacman-drake run drawer")
    assert "--json" in recipe and "-le 1" not in recipe  # no exit-status-only acceptance
