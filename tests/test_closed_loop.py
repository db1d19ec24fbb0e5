"""Closed loop in CI, short but real: Tac-Man opens the drawer and the door, judged by ground truth.

One TacManParams object — the same preliminary direction, the same Table I values — drives both;
nothing is tuned per object. Each episode ends as soon as ground truth passes the threshold.
"""

import copy
import math

import pytest

from tacman_drake.controller import TacManParams
from tacman_drake.evaluation import run_episode
from tacman_drake.scenario import load_scenario

PARAMS = TacManParams()
PARAMS_BEFORE = copy.deepcopy(PARAMS)


def _episode(name):
    scenario = load_scenario(name)
    scenario.controller = PARAMS
    return run_episode(scenario, "tacman", stop_on_success=True)


@pytest.fixture(scope="module")
def drawer():
    return _episode("drawer")


@pytest.fixture(scope="module")
def door():
    return _episode("cabinet_left")


def test_drawer_opens_250_mm(drawer):
    assert drawer["success"], drawer
    assert drawer["progress"] >= 0.25
    assert drawer["termination"] == "success"


def test_door_opens_60_degrees(door):
    assert door["success"], door
    assert door["progress"] >= math.radians(60)
    assert door["cycles"] >= 5  # the door needs recovery: straight pulling alone cannot follow the arc


@pytest.mark.parametrize("which", ["drawer", "door"])
def test_no_pad_slip_over_1_mm(which, request):
    record = request.getfixturevalue(which)
    assert record["max_slip_mm"] < 1.0, record


def test_same_controller_parameters_for_both(drawer, door):
    assert drawer["success"] and door["success"]
    assert PARAMS == PARAMS_BEFORE  # nothing was adapted into the shared parameters
