"""What an episode costs: real-time factor with and without the sensors, and where the time goes.

``tacman-drake bench SCENARIO --method M [--json]`` (tacman_drake.cli) runs, in one process:

1. **the episode** (``run_episode(..., stop_on_success=True)``): its real-time factor with the two
   GelSight sensors and the method in the loop, and the method's command sampled every
   ``MONITOR_PERIOD``;
2. **the same episode, plant only**: a station built without the sensors
   (``MakeTacManStation(..., sensors=False)``) driven open-loop by that command, linearly
   interpolated (``PiecewisePose``), for the same simulated time — the physics without the
   tactile readout or the method; the *sensing overhead* is the ratio of the two RTFs
   (1 = free);
3. **a profile** of the episode under ``cProfile``: the time inside each sensor update, the
   method's callbacks, the differential-IK update and the evaluator (its samples and the
   simulator monitor), and the rest of the simulator's step (the
   plant's discrete update: SAP, hydroelastic surfaces, and the framework), per call and as
   shares of the step. cProfile slows the Python parts (the sensor, the method, the IK wrapper)
   more than the C++ plant, so the shares lean towards Python; the RTFs of 1 and 2 are unprofiled.

Wall times are single runs on a shared machine: quote medians of several bench runs.
"""

import cProfile
import pstats
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.trajectories import PiecewisePose

from tacman_drake.baselines import GraspForceRamp
from tacman_drake.evaluation import run_episode, station_scenario
from tacman_drake.scenario import Scenario
from tacman_drake.station import MakeTacManStation, station_info


class CommandReplay(LeafSystem):
    """Replays a recorded X_WG command (piecewise linear in time) and the grasp-force ramp.

    .. pydrake_system::

        name: CommandReplay
        output_ports:
        - X_WG_command
        - grasp_force
    """

    def __init__(self, times, poses, grasp: GraspForceRamp):
        super().__init__()
        self._trajectory = PiecewisePose.MakeLinear(list(times), list(poses))
        self._grasp = grasp
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       lambda c, o: o.set_value(RigidTransform(
                                           self._trajectory.GetPose(c.get_time()).GetAsMatrix4())))
        self.DeclareVectorOutputPort("grasp_force", 1,
                                     lambda c, o: o.SetFromVector([self._grasp(c.get_time())]))


def _plant_only_rtf(scenario: Scenario, times, poses, t_end: float) -> float:
    station = MakeTacManStation(scenario, sensors=False)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    replay = builder.AddNamedSystem("replay", CommandReplay(
        times, poses, GraspForceRamp(scenario.grasp.force, scenario.grasp.ramp_time)))
    builder.Connect(replay.GetOutputPort("X_WG_command"), station.GetInputPort("X_WG_command"))
    builder.Connect(replay.GetOutputPort("grasp_force"), station.GetInputPort("grasp_force"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(0.0)
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(t_end)
    return t_end / (time.perf_counter() - t0)


def _find(stats: pstats.Stats, file_suffix: str, func: str):
    """(calls, cumulative seconds) of the function ``func`` defined in a file ending in
    ``file_suffix`` (summed over matches), or (0, 0.0)."""
    calls, cum = 0, 0.0
    for (filename, _, name), (_, ncalls, _, cumtime, _) in stats.stats.items():
        if name == func and filename.replace("\\", "/").endswith(file_suffix):
            calls += ncalls
            cum += cumtime
    return calls, cum


def _profile_split(scenario: Scenario, method: str, simulation_time) -> dict:
    profiler = cProfile.Profile()
    profiler.enable()
    record = run_episode(scenario, method, simulation_time=simulation_time, stop_on_success=True)
    profiler.disable()
    stats = pstats.Stats(profiler)
    steps = max(1, int(round(record["sim_time_s"] / scenario.plant_config.time_step)))
    # Simulator.AdvanceTo is C++: its cumulative time holds the plant's steps and every Python
    # callback the diagram makes, the three below among them.
    # (cProfile names it "<built-in method pydrake.systems.analysis.AdvanceTo>".)
    advance = sum(cum for (_, _, name), (_, _, _, cum, _) in stats.stats.items()
                  if name.endswith("AdvanceTo>") or name.endswith("'AdvanceTo'"))
    # every method callback runs inside schema.method_callback's wrapper: its events for a tactile
    # method, its output calculations for a baseline
    parts = {"sensor": _find(stats, "tacman_drake/sensor.py", "_update"),
             "controller": _find(stats, "tacman_drake/schema.py", "wrapped"),
             "diff_ik": _find(stats, "tacman_drake/arm.py", "_update"),
             # the ground-truth evaluator's samples and the simulator monitor called after each step
             "evaluator": tuple(map(sum, zip(_find(stats, "tacman_drake/evaluator.py", "_update"),
                                             _find(stats, "tacman_drake/evaluation.py", "__call__"))))}
    inside = sum(cum for _, cum in parts.values())
    plant = max(advance - inside, 0.0)
    total = max(advance, 1e-12)
    out = {"profiled_wall_s": round(total, 3), "plant_steps": steps,
           "plant_ms_per_step": round(1e3 * plant / steps, 4), "plant_share": round(plant / total, 3)}
    for name, (calls, cum) in parts.items():
        out[f"{name}_calls"] = int(calls)
        out[f"{name}_ms_per_call"] = round(1e3 * cum / calls, 4) if calls else None
        out[f"{name}_share"] = round(cum / total, 3)
    return out


def bench_episode(scenario: Scenario, method: str, *, simulation_time=None) -> dict:
    """The three measurements of the module docstring, as one JSON-ready dict."""
    times, poses = [], []

    def monitor(t, view):
        times.append(t)
        poses.append(RigidTransform(view.controller.GetOutputPort("X_WG_command").Eval(
            view.controller_context)))

    record = run_episode(scenario, method, simulation_time=simulation_time, stop_on_success=True,
                         monitor=monitor)
    t_end = record["sim_time_s"]
    rtf = record["rtf"]
    rtf_plant = _plant_only_rtf(station_scenario(scenario, method), times, poses, t_end)
    return {"bench": "episode", "scenario": scenario.name, "method": method,
            "time_step": scenario.plant_config.time_step, "sim_time_s": t_end,
            "wall_time_s": record["wall_time_s"], "success": record["success"],
            "rtf": rtf, "rtf_plant_only": round(float(rtf_plant), 3),
            "sensing_overhead": round(float(rtf / rtf_plant), 3) if rtf else None,
            "profile": _profile_split(scenario, method, simulation_time)}


def sensor_read_cost(scenario: Scenario, calls: int) -> dict:
    """The sensor's readout on a settled grasp: median ms per call over five blocks of ``calls``."""
    station = MakeTacManStation(scenario)
    info = station_info(station)
    context = station.CreateDefaultContext()
    station.GetInputPort("X_WG_command").FixValue(context, info.X_WG0)
    station.GetInputPort("grasp_force").FixValue(context, [scenario.grasp.force])
    sim = Simulator(station, context)
    sim.AdvanceTo(scenario.grasp.ramp_time + scenario.grasp.settle_time)
    contact = station.GetOutputPort("contact_results").Eval(context)
    poses = station.GetOutputPort("body_poses").Eval(context)
    sensor = station.GetSubsystemByName("gelsight_left")
    blocks = []
    for _ in range(5):  # five timed blocks: the median is robust to a noisy shared machine
        t0 = time.perf_counter()
        for _ in range(calls):
            sensor.read(contact, poses)
        blocks.append(1e3 * (time.perf_counter() - t0) / calls)
    n_faces = [contact.hydroelastic_contact_info(k).contact_surface().num_faces()
               for k in range(contact.num_hydroelastic_contacts())]
    return {"bench": "sensor_read", "scenario": scenario.name,
            "per_call_ms": round(float(np.median(blocks)), 4),
            "min_block_ms": round(min(blocks), 4), "calls": 5 * calls, "contact_faces": n_faces}
