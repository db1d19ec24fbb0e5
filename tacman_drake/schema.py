"""What the systems, the CLI and analysis/ share, defined once and free of pydrake: the
controllers' stages and terminations, the constraint vector's names, the episode log's keys,
the methods' own error (:class:`MethodError`).

``tacman_drake.controller`` re-exports :class:`Stage`, :class:`Termination` and
:data:`CONSTRAINT_NAMES`; ``tacman-drake --help`` and the plots import this module without
importing Drake.
"""

import enum
import functools



class MethodError(RuntimeError):
    """An exception raised inside a method's own computation (a callback wrapped by
    :func:`method_callback`: its update or initialization events, the outputs it computes). An
    episode that ends with one is a ``controller_error``; anything else the simulator raises is a
    ``simulator_error``. The original exception is ``__cause__``."""


def method_callback(fn):
    """Wraps a method system's callback so that what it raises reaches the simulator's caller as a
    :class:`MethodError` (from the original exception). Use it on every event handler and output
    calculation a method declares."""

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except MethodError:
            raise
        except Exception as e:  # noqa: BLE001 — re-raised, attributed to the method
            raise MethodError(f"{type(e).__name__}: {e}") from e

    return wrapped


class Stage(enum.IntEnum):
    """Controller stages. CALIBRATE lasts no time: C_1 and ε are taken in the tick that ends the
    grasp, which then executes (or faults), so logs go GRASP → EXECUTE."""

    GRASP = 0
    CALIBRATE = 1
    EXECUTE = 2
    RECOVER = 3
    DONE = 4
    FAULT = 5


class Termination(enum.IntEnum):
    RUNNING = 0
    TRAVEL_BUDGET = 1
    STALLED = 2
    CONTACT_LOST = 3
    FAULT_MARKERS = 4
    """A bad input on the robot's side: a pad with no marker left, a wrong-length reading, or a
    non-finite X_GS or X_WG_measured (the fault message names the port)."""
    FAULT_CALIBRATION = 5
    MAX_CYCLES = 6
    REACH_LIMIT = 7
    """The arm could not follow its command (differential IK held, or a joint or reach limit)."""
    HANDLE_STOPPED = 8
    """The handle stopped moving under the pull (end of travel or a blocked mechanism)."""
    SENSOR_STALE = 9
    """A pad stopped publishing: no new sequence number for ``stale_periods`` frame periods."""
    FAULT_FIT = 10
    """The contact fit had fewer than 3 correspondences (Kabsch is undetermined)."""


CONSTRAINT_NAMES = ("dN_max", "dS_max", "f_s", "f_d", "epsilon", "n_contact")
"""The tactile methods' ``constraints`` output: ΔN_max, ΔS_max, f_s, f_d, ε, contact count
(m, m, –, m, m, –)."""

LOG_KEYS = ("t", "q_object", "stage", "cycles", "constraints", "X_WG_command", "X_WG_measured",
            "markers_left", "markers_right", "grasp_force")
"""The time series of an episode log (``run --log RUN.npz``; ``evaluation.EpisodeLog``)."""
