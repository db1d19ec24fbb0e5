"""What an episode costs: real-time factor with and without the sensors, and where the time goes.

``tacman-drake bench SCENARIO --method M [--json]`` (tacman_drake.cli) runs, in one process:

1. **the episode** (``run_episode(..., stop_on_success=True)``): its real-time factor with the two
   GelSight sensors and the method in the loop, and the method's two commands (X_WG_command,
   grasp_force) recorded after every simulator step (:class:`CommandRecorder`, a
   ``step_monitor``). The recorder's own time (≈ 0.15 ms a step, 6 % of the drawer episode's
   wall time) is measured and taken out: ``rtf`` is the simulated time over the episode's wall
   time less ``recorder_wall_s`` (``rtf_with_recorder`` keeps the raw figure);
2. **the same episode, plant only**: a station built without the sensors
   (``MakeTacManStation(..., sensors=False)``) driven open-loop by those commands, replayed
   sample for sample (:class:`CommandReplay`), for the same simulated time. The plant receives
   the episode's inputs at every step, so it repeats the episode's physics exactly —
   ``replay_state_error`` is the largest difference of the plant's positions and velocities at
   the end (0 when exact) — without the tactile readout or the method. The *sensing overhead* is
   the ratio of the two RTFs (1 = free), the price of the sensors and the method alone;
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

from tacman_drake.evaluation import run_episode, station_scenario
from tacman_drake.scenario import Scenario
from tacman_drake.sensor import contact_surface_in_pad
from tacman_drake.station import MakeTacManStation, station_info
from tacman_drake.validation import check_int


class CommandReplay(LeafSystem):
    """Replays the commands an episode sent the station, sample for sample.

    ``times`` (s, increasing) are the episode's update instants and ``poses[i]`` (X_WG_command),
    ``forces[i]`` (grasp_force, N) what the station read from the method at t_i
    (:class:`CommandRecorder`). The output at time t is sample i with the largest t_i ≤ t
    (compared exactly), so a replayed station is given at every update the inputs it read in
    the episode.

    .. pydrake_system::

        name: CommandReplay
        output_ports:
        - X_WG_command
        - grasp_force
    """

    def __init__(self, times, poses, forces):
        super().__init__()
        self._times = np.asarray(times, dtype=float)
        self._poses = [RigidTransform(X) for X in poses]
        self._forces = np.asarray(forces, dtype=float).reshape(-1)
        if not (len(self._times) == len(self._poses) == len(self._forces) > 0):
            raise ValueError("CommandReplay needs as many poses and forces as times, at least one")
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       lambda c, o: o.set_value(self._poses[self._index(c)]))
        self.DeclareVectorOutputPort("grasp_force", 1,
                                     lambda c, o: o.SetFromVector([self._forces[self._index(c)]]))

    def _index(self, context) -> int:
        # the last sample at or before t, compared exactly: the episode had steps ending at both
        # 0.15 and 0.15000000000000002 (the 3 ms and the 10 ms grids), with different ramp forces
        return max(int(np.searchsorted(self._times, context.get_time(), side="right")) - 1, 0)


class CommandRecorder:
    """A ``run_episode`` ``step_monitor``: what the station read from the method at every update
    instant, and the plant's state at the end (to check that the replay is exact).

    Drake's simulator applies a step's unrestricted updates (the tactile methods' ticks) before
    its discrete updates (the plant, the differential IK), and calls its monitor at the end of
    the step, before the next instant's updates. So the values the station read at t_i are the
    method's outputs as they stand at the following monitor call, evaluated at time t_i: on a
    context of the method's own holding a copy of its state, set back to t_i (the grasp force's
    ramp depends on time; neither output depends on the method's inputs). The live context is
    only read, so the recording changes nothing in the episode. A method that caches its grasp
    force with its state (``GRASP_FORCE_TRACKS_TIME`` false: the paper's controller) gave the
    station, during the grasp ramp, the value cached at the first read after its update, where
    the replay gives the ramp at each instant: there ``replay_state_error`` is small, not 0
    (≈ 1e-6 on the drawer)."""

    def __init__(self):
        self.times, self.poses, self.forces = [], [], []
        self.final_state = None
        self.wall_s = 0.0  # wall time spent in this recorder's calls, s
        self._t_prev = None
        self._scratch = None

    def _sample(self, view, t):
        if self._scratch is None:
            self._scratch = view.controller.CreateDefaultContext()
        context = self._scratch
        context.SetTimeStateAndParametersFrom(view.controller_context)
        context.SetTime(t)
        self.times.append(t)
        self.poses.append(RigidTransform(view.controller.GetOutputPort("X_WG_command").Eval(context)))
        self.forces.append(float(view.controller.GetOutputPort("grasp_force").Eval(context)[0]))

    def __call__(self, t, view):
        t0 = time.perf_counter()
        if self._t_prev is None or t > self._t_prev:  # a new instant: the previous one is complete
            if self._t_prev is not None:
                self._sample(view, self._t_prev)
            self._t_prev = t
            self.final_state = np.array(view.plant.GetPositionsAndVelocities(view.plant_context))
        self.wall_s += time.perf_counter() - t0


def _plant_only_run(scenario: Scenario, recorder: CommandRecorder, t_end: float) -> tuple:
    """(RTF, the plant's largest |Δ| of positions and velocities against the episode's at t_end)."""
    station = MakeTacManStation(scenario, sensors=False)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    replay = builder.AddNamedSystem("replay", CommandReplay(recorder.times, recorder.poses, recorder.forces))
    builder.Connect(replay.GetOutputPort("X_WG_command"), station.GetInputPort("X_WG_command"))
    builder.Connect(replay.GetOutputPort("grasp_force"), station.GetInputPort("grasp_force"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(0.0)
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(t_end)
    rtf = t_end / (time.perf_counter() - t0)
    plant = station.GetSubsystemByName("plant")
    x = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(simulator.get_context()))
    return rtf, float(np.max(np.abs(x - recorder.final_state)))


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
    recorder = CommandRecorder()
    record = run_episode(scenario, method, simulation_time=simulation_time, stop_on_success=True,
                         step_monitor=recorder)
    t_end = record["sim_time_s"]
    wall = record["wall_time_s"] - recorder.wall_s  # the episode without the recorder's own time
    rtf = round(t_end / wall, 3) if wall > 0 else None
    rtf_plant, replay_error = _plant_only_run(station_scenario(scenario, method), recorder, t_end)
    return {"bench": "episode", "scenario": scenario.name, "method": method,
            "time_step": scenario.plant_config.time_step, "sim_time_s": t_end,
            "wall_time_s": record["wall_time_s"], "success": record["success"],
            "rtf": rtf, "rtf_with_recorder": record["rtf"],
            "recorder_wall_s": round(recorder.wall_s, 4), "rtf_plant_only": round(float(rtf_plant), 3),
            "replay_state_error": replay_error,
            "sensing_overhead": round(float(rtf / rtf_plant), 3) if rtf else None,
            "profile": _profile_split(scenario, method, simulation_time)}


def sensor_read_cost(scenario: Scenario, calls: int) -> dict:
    """The sensor's readout on a settled grasp: median ms per call over five blocks of ``calls``
    (≥ 1; ValueError otherwise); ``surface_fetch_ms``, the part of a call that fetches the left
    pad's contact surfaces (``surface_vertices`` of them; None without a hydroelastic surface)."""
    calls = check_int("sensor_read_cost: calls per block", calls, 1)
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
    surfaces = [contact.hydroelastic_contact_info(k).contact_surface()
                for k in range(contact.num_hydroelastic_contacts())]
    n_faces = [s.num_faces() for s in surfaces]
    # The part of a read that fetches the pad's contact surfaces into the pad frame, as read() does:
    # mostly pybind calls (one per vertex: PolygonSurfaceMesh has no bulk accessor), the rest one
    # numpy transform; the pressures read later at the needed vertices are not in it. None when
    # the pad reads no hydroelastic surface (a distributed pad: point contacts).
    pad = sensor.pad_geometries
    mine = [s for s in surfaces if s.id_M() in pad or s.id_N() in pad]
    X_PW = RigidTransform()
    fetch = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            for surface in mine:
                contact_surface_in_pad(surface, X_PW)
        fetch.append(1e3 * (time.perf_counter() - t0) / calls)
    return {"bench": "sensor_read", "scenario": scenario.name,
            "per_call_ms": round(float(np.median(blocks)), 4),
            "min_block_ms": round(min(blocks), 4), "calls": 5 * calls, "contact_faces": n_faces,
            "surface_fetch_ms": round(float(np.median(fetch)), 4) if mine else None,
            "surface_vertices": [s.num_vertices() for s in mine]}
