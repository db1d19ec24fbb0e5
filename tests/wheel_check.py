"""Checks what ``tacman-drake run ... --json`` printed: that the episode actually ran.

``make wheel-check`` runs one episode from the installed wheel through this script. An exit
status alone does not tell an episode that failed (documented status 1: the record says
``success: false``) from an uncaught exception (Python also exits with 1). So the last line of
stdout must be the episode's JSON record, and the record must show a simulated episode:

* ``scenario`` and ``method``: non-empty strings (and the expected ones, if given);
* ``sim_time_s``: a finite number > 0;
* ``termination``: one of :data:`KNOWN_TERMINATIONS`, not an error record's
  (``simulator_error``, ``controller_error``, ``nonfinite_state``), and no ``error`` key;
* ``success``: a bool that agrees with the exit status (0: success, 1: episode failed).

Usage::

    python tests/wheel_check.py [--scenario S] [--method M] -- tacman-drake run drawer --json ...
    tacman-drake run drawer --json > out; python tests/wheel_check.py --status $? < out

Exits 0 and prints a one-line summary when the record passes, else 1 with the reason on stderr.
Standard library only: it runs with any Python, outside the package's venv.
"""

import argparse
import json
import math
import subprocess
import sys

#: ``termination`` of an episode that ran: the controllers' ``Termination`` names (lower case,
#: without ``running``: code 0 is reported as one of the three below) and the evaluator's own.
#: tests/test_wheel_check.py keeps this in step with ``tacman_drake.schema.Termination``.
KNOWN_TERMINATIONS = frozenset({
    "travel_budget", "stalled", "contact_lost", "fault_markers", "fault_calibration",
    "max_cycles", "reach_limit", "handle_stopped", "sensor_stale", "fault_fit",
    "success", "timeout", "completed",
})
#: ``termination`` of an error record: the simulation could not finish the episode.
ERROR_TERMINATIONS = frozenset({"simulator_error", "controller_error", "nonfinite_state"})
#: ``tacman-drake run``: 0 when the episode succeeded, 1 when it ran and failed.
STATUS_SUCCESS, STATUS_EPISODE_FAILED = 0, 1


class WheelCheckError(Exception):
    """The output is not a record of an episode that ran."""


def last_record(stdout: str) -> dict:
    """The JSON object on the last non-empty line of ``stdout``."""
    lines = [line for line in stdout.splitlines() if line.strip()]
    if not lines:
        raise WheelCheckError("no output on stdout (expected the episode's JSON record)")
    try:
        record = json.loads(lines[-1])
    except json.JSONDecodeError as e:
        raise WheelCheckError(f"last line of stdout is not JSON ({e}): {lines[-1][:200]!r}") from None
    if not isinstance(record, dict):
        raise WheelCheckError(f"last line of stdout is not a JSON object: {lines[-1][:200]!r}")
    return record


def check_record(record: dict, *, scenario: str | None = None, method: str | None = None) -> None:
    """Raises WheelCheckError unless ``record`` is that of an episode that ran."""
    for key, expected in (("scenario", scenario), ("method", method)):
        value = record.get(key)
        if not isinstance(value, str) or not value:
            raise WheelCheckError(f"record has no {key!r} (got {value!r})")
        if expected is not None and value != expected:
            raise WheelCheckError(f"record's {key} is {value!r}, expected {expected!r}")
    t = record.get("sim_time_s")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t <= 0:
        raise WheelCheckError(f"sim_time_s must be a finite number > 0, got {t!r}")
    termination = record.get("termination")
    if not isinstance(termination, str) or not termination:
        raise WheelCheckError(f"record has no 'termination' (got {termination!r})")
    if termination in ERROR_TERMINATIONS or "error" in record:
        raise WheelCheckError(f"error record: termination {termination!r}, "
                              f"error {record.get('error')!r}")
    if termination not in KNOWN_TERMINATIONS:
        raise WheelCheckError(f"unknown termination {termination!r} "
                              f"(known: {', '.join(sorted(KNOWN_TERMINATIONS))})")
    if not isinstance(record.get("success"), bool):
        raise WheelCheckError(f"record has no boolean 'success' (got {record.get('success')!r})")


def check_output(stdout: str, status: int | None = None, **expected) -> dict:
    """The record on stdout's last line, checked; with ``status`` (the command's exit status),
    also that it is 0 for a successful episode and 1 for a failed one (anything else, e.g. 2 for
    a bad scenario or a negative status for a signal, is a crash)."""
    if status is not None and status not in (STATUS_SUCCESS, STATUS_EPISODE_FAILED):
        raise WheelCheckError(f"exit status {status} (0: success, 1: episode failed; "
                              "anything else is a crash)")
    record = last_record(stdout)
    check_record(record, **expected)
    if status is not None:
        want = STATUS_SUCCESS if record["success"] else STATUS_EPISODE_FAILED
        if status != want:
            raise WheelCheckError(f"exit status {status} but the record says success "
                                  f"{record['success']} (expected status {want})")
    return record


def summary(record: dict) -> str:
    return (f"{record['scenario']}/{record['method']}: {record['sim_time_s']} s simulated, "
            f"termination {record['termination']}, success {record['success']}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--status", type=int, default=None,
                        help="the exit status of the command whose stdout is on stdin")
    parser.add_argument("--scenario", default=None, help="the record's expected scenario")
    parser.add_argument("--method", default=None, help="the record's expected method")
    parser.add_argument("command", nargs=argparse.REMAINDER,
                        help="-- COMMAND ...: run it (stderr passes through) and check its stdout "
                             "and exit status; without it, stdin is checked")
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if command:
        if args.status is not None:
            parser.error("--status is for stdin; with a COMMAND its own exit status is used")
        try:
            proc = subprocess.run(command, stdout=subprocess.PIPE, text=True)
        except OSError as e:
            print(f"wheel_check: FAIL: cannot run {command[0]}: {e}", file=sys.stderr)
            return 1
        stdout, status = proc.stdout, proc.returncode
    else:
        stdout, status = sys.stdin.read(), args.status
    lines = stdout.strip().splitlines()
    if lines:
        print(lines[-1])  # the record (or whatever came instead), as the target used to show it
    try:
        record = check_output(stdout, status, scenario=args.scenario, method=args.method)
    except WheelCheckError as e:
        print(f"wheel_check: FAIL: {e}", file=sys.stderr)
        return 1
    print(f"wheel_check: ok: {summary(record)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
