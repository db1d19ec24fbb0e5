"""The rigs more than one test file uses, as fixtures.

- ``run_script``: a repository script (diagrams/, analysis/) in a subprocess, as the user runs it
  (tests/test_fem.py, tests/test_slip.py);
- ``controller_rig`` / ``servo_rig``: a TacManController / TacManServo on its own, its inputs
  fixed by hand (tests/test_controller.py, tests/test_servo.py); both are :class:`SystemRig`.

Nothing here imports pydrake or the package at collection time (tests/test_layers.py and the
pure tests must not pay for it): the rigs import what they need when a test asks for one.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------------------------
# Repository scripts
# ----------------------------------------------------------------------------------------------

def script_env() -> dict:
    """The environment a script runs in: this process's, with the checkout first on PYTHONPATH and
    matplotlib's Agg backend (no display)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="session")
def run_script():
    """``run_script(script, *args, timeout=60)``: runs a repository script (a path) with
    ``sys.executable`` from the repository root in :func:`script_env`, and returns the
    ``subprocess.CompletedProcess`` (stdout and stderr captured as text; the exit status is left
    to the caller to check). ``timeout``, s, only catches a hang. Session-scoped, so that the
    module-scoped fixtures running a script once per file can use it."""

    def run(script, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True,
                              env=script_env(), cwd=ROOT, timeout=timeout, check=False)

    return run


# ----------------------------------------------------------------------------------------------
# A controller system on its own (no plant)
# ----------------------------------------------------------------------------------------------

# The rigs' grasp, which tactile_inputs.GRASP_DONE (ramp + settle) assumes.
RIG_GRASP_FORCE = 16.0  # N per pad
RIG_RAMP_TIME = 0.2     # s
RIG_SETTLE_TIME = 0.4   # s


class SystemRig:
    """A TacManController or TacManServo (``c``) with its own context (``ctx``) and simulator
    (``sim``, initialized): both pads read the rest grid (tactile_inputs.REST), the pads sit at
    tactile_inputs.X_GS and the measured gripper pose is the start pose X_WG0, all fixed values
    a test changes by hand."""

    def __init__(self, system):
        from pydrake.systems.analysis import Simulator

        from tactile_inputs import REST, X_GS, X_WG0

        self.c = system
        self.ctx = system.CreateDefaultContext()
        self.set_markers(REST, REST)
        for side in ("left", "right"):
            self.c.GetInputPort(f"X_GS_{side}").FixValue(self.ctx, X_GS[side])
        self.set_measured(X_WG0)
        self.sim = Simulator(self.c, self.ctx)
        self.sim.Initialize()

    def set_markers(self, left, right):
        self.c.GetInputPort("markers_left").FixValue(self.ctx, np.asarray(left).ravel())
        self.c.GetInputPort("markers_right").FixValue(self.ctx, np.asarray(right).ravel())

    def set_measured(self, X):
        self.c.GetInputPort("X_WG_measured").FixValue(self.ctx, X)

    def advance(self, t):
        self.sim.AdvanceTo(t)

    def out(self, name):
        return self.c.GetOutputPort(name).Eval(self.ctx)

    def stage(self):
        from tacman_drake.controller import Stage

        return Stage(int(self.out("stage")[0]))

    def termination(self):
        from tacman_drake.controller import Termination

        return Termination(int(self.out("termination")[0]))

    def command(self):
        from pydrake.math import RigidTransform

        # Copy: Eval returns the cached value, which the next evaluation overwrites.
        return RigidTransform(self.out("X_WG_command"))

    def constraints(self):
        return self.out("constraints")

    def calibrated(self, depth=1.0e-3):
        """Presses both pads ``depth`` (m) deep and runs to just past the grasp: the rig, in
        EXECUTE."""
        from tacman_drake.controller import Stage

        from tactile_inputs import GRASP_DONE, pressed

        self.set_markers(pressed(depth), pressed(depth))
        self.advance(GRASP_DONE + 1e-6)
        assert self.stage() == Stage.EXECUTE
        return self


@pytest.fixture
def controller_rig():
    """``controller_rig(params=None)``: a :class:`SystemRig` of ``TacManController(params or
    TacManParams())`` squeezing 16 N, ramped over 0.2 s and settled 0.4 s."""
    from tacman_drake.controller import TacManController, TacManParams

    def make(params=None) -> SystemRig:
        return SystemRig(TacManController(params or TacManParams(), grasp_force=RIG_GRASP_FORCE,
                                          ramp_time=RIG_RAMP_TIME, settle_time=RIG_SETTLE_TIME))

    return make


@pytest.fixture
def servo_rig():
    """``servo_rig(params=None, bounds=None)``: a :class:`SystemRig` of ``TacManServo(bounds or
    TacManParams(), params or ServoParams())`` with the controller rig's grasp."""
    from tacman_drake.controller import TacManParams
    from tacman_drake.servo import ServoParams, TacManServo

    def make(params=None, bounds=None) -> SystemRig:
        return SystemRig(TacManServo(bounds or TacManParams(), params or ServoParams(),
                                     grasp_force=RIG_GRASP_FORCE, ramp_time=RIG_RAMP_TIME,
                                     settle_time=RIG_SETTLE_TIME))

    return make
