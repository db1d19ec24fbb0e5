"""Hand-made tactile inputs for the controllers' system tests (tests/test_controller.py,
tests/test_servo.py): the rest grid, the pads' poses in G, a start pose and a pressed bar; and
the station run open loop (the sensors' tests)."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from tacman_drake.gripper import GelParams

REST = GelParams().marker_positions()
Q = 0.0088  # half opening, m
X_GS = {"left": RigidTransform([Q, 0, 0]),
        "right": RigidTransform(RotationMatrix.MakeZRotation(np.pi), [-Q, 0, 0])}
X_WG0 = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.7, 0.05, 0.35])
GRASP_DONE = 0.6  # ramp 0.2 s + settle 0.4 s


def pressed(depth=1.0e-3):
    """A flat bar across the middle five rows (|z| ≤ 6 mm) at the given depth."""
    p = REST.copy()
    p[np.abs(REST[:, 2]) <= 0.0061, 0] = depth
    return p


def open_loop_station(scenario, grasp_force=16.0):
    """(station, context, simulator) of ``scenario``'s station with the command held at the start
    grasp and a constant squeeze (N per pad), initialized."""
    from pydrake.systems.analysis import Simulator

    from tacman_drake.station import MakeTacManStation, station_info

    station = MakeTacManStation(scenario)
    ctx = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(ctx, station_info(station).X_WG0)
    station.GetInputPort("grasp_force").FixValue(ctx, [grasp_force])
    sim = Simulator(station, ctx)
    sim.Initialize()
    return station, ctx, sim
