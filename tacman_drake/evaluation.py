"""Episode runner: builds the station, plugs a method in, simulates, judges by ground truth.

Ground truth (the object's joint position, pad-vs-handle slip) is read here, by the evaluator,
and never handed to a controller.
"""

import dataclasses
import functools
import importlib.metadata
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from tacman_drake.articulation import ArticulationEstimate, axis_angle_error
from tacman_drake.evaluator import (
    CONTACT_EPSILON,
    EVALUATOR_PERIOD,
    EpisodeEvaluator,
    EvaluatorSummary,
    initial_accumulators,
)
from tacman_drake.gripper import reference_pad_body_name
from tacman_drake.io import atomic_output, check_output_path, write_text_atomic
from tacman_drake.methods import DEFAULT_METHOD, get_method
from tacman_drake.objects import ObjectKinematics, joint_type, progress_unit
from tacman_drake.perturb import resolve_scenario
from tacman_drake.preprocess import make_preprocessor
from tacman_drake.replay import add_replay_visualizers, replay_html
from tacman_drake.scenario import Scenario, scenario_hash
from tacman_drake.schema import LOG_KEYS, MethodError, Stage, Termination
from tacman_drake.station import MakeTacManStation, station_info
from tacman_drake.tactile import TACTILE_INPUTS

__all__ = ["CONTACT_EPSILON", "EpisodeLog", "EpisodeMonitor", "EpisodeOutcome", "EpisodeView",
           "MethodReadout", "build_episode_diagram", "code_versions", "episode_record", "failure_kind",
           "make_method",
           "method_readout", "run_episode", "station_scenario", "stderr_progress", "StderrProgress"]

MONITOR_PERIOD = EVALUATOR_PERIOD  # s: the evaluator samples ground truth, markers and the log this often


def make_method(scenario: Scenario, method: str, X_WG0: RigidTransform):
    """The system of the registered ``method`` for ``scenario``, from the grasp X_WG0
    (:meth:`tacman_drake.methods.Method.build`)."""
    return get_method(method).build(scenario, X_WG0)


@functools.lru_cache(maxsize=1)
def code_versions() -> dict:
    """The package's and Drake's versions and the git commit of the package's source tree
    ("unknown" outside a git checkout, e.g. an installed wheel; "+dirty" with uncommitted changes
    to tracked files outside ``docs/``)."""
    def version(dist):
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            return "unknown"

    commit = "unknown"
    src = Path(__file__).resolve().parent.parent
    try:
        top = subprocess.run(["git", "-C", str(src), "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        if Path(top).resolve() != src:  # an installed copy that happens to sit inside some repository
            raise subprocess.SubprocessError
        out = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        # docs/ (pages, figures, the committed records a suite run appends to) runs no episode:
        # a run writing its records there is still at the commit.
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no",
                                "--", ".", ":(exclude)docs"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        if out:
            commit = out + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return {"package_version": version("tacman-drake"), "drake_version": version("drake"),
            "git_commit": commit}


class EpisodeLog:
    """Time series of one episode, sampled every MONITOR_PERIOD s; saved as one .npz file.

    Arrays (T samples): ``t`` [s]; ``q_object`` (ground truth, m or rad — evaluator only);
    ``stage``, ``cycles`` (controller; −1 for methods without them); ``constraints`` (T, 6):
    ΔN_max, ΔS_max, f_s, f_d, ε, contact count; ``X_WG_command``, ``X_WG_measured`` (T, 4, 4);
    ``markers_left``, ``markers_right`` (T, n, 3) p_SM [m]; ``grasp_force`` [N]. Constants:
    ``markers_rest`` (n, 3); ``bounds``: α·(e_n, e_s, δ0, d); ``meta``: JSON text.
    """

    KEYS = LOG_KEYS

    def __init__(self):
        self.rows = {k: [] for k in self.KEYS}

    def append(self, **values):
        for k in self.KEYS:
            self.rows[k].append(np.array(values[k], dtype=float))

    def save(self, path, *, markers_rest, bounds, meta: dict):
        """Writes atomically (temporary file + rename): an interrupted run never leaves half a file."""
        arrays = {k: np.array(v) for k, v in self.rows.items()}
        with atomic_output(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, markers_rest=np.asarray(markers_rest), bounds=np.asarray(bounds),
                                meta=np.array(json.dumps(meta)), **arrays)


def station_scenario(scenario: Scenario, method: str) -> Scenario:
    """The scenario the station is built from for ``method`` (the registry's ``station``: e.g. a
    torque-controlled arm for ``impedance``, the servo's null-space centring gain for ``servo``)."""
    return get_method(method).station_scenario(scenario)


def build_episode_diagram(scenario: Scenario, method: str = DEFAULT_METHOD, meshcat=None):
    """The station with ``method`` plugged in and the evaluator beside it: (diagram, station,
    controller, StationInfo). The evaluator is the diagram's subsystem ``evaluator``
    (:class:`~tacman_drake.evaluator.EpisodeEvaluator`).

    The controller sees only the station's robot-side outputs (markers, X_GS, X_WG_measured),
    through the pre-processing step when ``scenario.preprocess.enabled``; the evaluator reads the
    plant and the raw marker ports. The scenario's ``perturb`` block is resolved first
    (:func:`~tacman_drake.perturb.resolve_scenario`), once, for both the station and the method
    (a resolved scenario is taken as it is).
    """
    entry = get_method(method)
    scenario, _ = resolve_scenario(entry.station_scenario(scenario))  # as it is, if resolved
    station = MakeTacManStation(scenario, meshcat)
    info = station_info(station)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    controller = builder.AddNamedSystem(method, entry.build(scenario, info.X_WG0))
    builder.Connect(controller.GetOutputPort("X_WG_command"), station.GetInputPort("X_WG_command"))
    builder.Connect(controller.GetOutputPort("grasp_force"), station.GetInputPort("grasp_force"))
    if entry.tactile:
        source = {name: station.GetOutputPort(name) for name in TACTILE_INPUTS}
        if scenario.preprocess.enabled:  # the pre-processing step between the sensors and the method
            pre = builder.AddNamedSystem("tactile_preprocessor", make_preprocessor(scenario))
            for side in ("left", "right"):
                for kind in ("markers", "frame_stamp"):
                    name = f"{kind}_{side}"
                    builder.Connect(station.GetOutputPort(name), pre.GetInputPort(name))
                    source[name] = pre.GetOutputPort(name)
        for name in TACTILE_INPUTS:
            builder.Connect(source[name], controller.GetInputPort(name))
    plant = station.GetSubsystemByName("plant")
    evaluator = builder.AddNamedSystem("evaluator", EpisodeEvaluator(
        plant, info.object_instance,
        [plant.GetBodyByName(reference_pad_body_name(scenario.gel, side), info.gripper)
         for side in ("left", "right")],
        plant.GetBodyByName("handle", info.object_instance), ObjectKinematics(scenario.object),
        n_markers=scenario.gel.marker_rows * scenario.gel.marker_cols,
        t_settled=scenario.grasp.ramp_time + scenario.grasp.settle_time, period=MONITOR_PERIOD))
    for name in ("plant_state", "body_poses", "markers_left", "markers_right"):
        builder.Connect(station.GetOutputPort(name), evaluator.GetInputPort(name))
    if meshcat is not None:  # the replay: camera framing and both pads' marker fields
        add_replay_visualizers(builder, station, scenario, info, meshcat)
    diagram = builder.Build()
    diagram.set_name("tacman_episode")
    return diagram, station, controller, info


@dataclasses.dataclass(frozen=True)
class EpisodeView:
    """What a :func:`run_episode` monitor sees: the episode's systems and their contexts.

    For reading only (e.g. the ground-truth pose of a body for an experiment's own record);
    writing to a context changes the episode.
    """

    diagram: object
    context: object
    station: object
    station_context: object
    plant: object
    plant_context: object
    controller: object
    controller_context: object
    info: object  # StationInfo: model instances and the start pose
    evaluator: object = None
    evaluator_context: object = None

    @staticmethod
    def of(diagram, context, station, controller, info) -> "EpisodeView":
        """The view of an episode diagram of :func:`build_episode_diagram` in ``context``."""
        plant = station.GetSubsystemByName("plant")
        evaluator = diagram.GetSubsystemByName("evaluator")
        return EpisodeView(diagram, context, station, station.GetMyContextFromRoot(context), plant,
                           plant.GetMyContextFromRoot(context), controller,
                           controller.GetMyContextFromRoot(context), info, evaluator,
                           evaluator.GetMyContextFromRoot(context))


def run_episode(scenario: Scenario, method: str = DEFAULT_METHOD, *, seed: Optional[int] = None,
                simulation_time: Optional[float] = None, progress=None,
                stop_on_success: bool = False, log_path=None, html_path=None,
                monitor: Optional[Callable[[float, EpisodeView], None]] = None,
                step_monitor: Optional[Callable[[float, EpisodeView], None]] = None) -> dict:
    """Runs one episode and returns the result record (see README "Result record").

    ``log_path``: save an :class:`EpisodeLog` (.npz). ``html_path``: save a self-contained
    Meshcat replay (Meshcat served on loopback only). ``monitor(t, view)``: called once at
    t = 0 (after ``Simulator.Initialize``) and after every evaluator sample (every
    ``MONITOR_PERIOD`` s of simulated time), with an :class:`EpisodeView`.
    ``step_monitor(t, view)``: called after ``Simulator.Initialize`` and after every simulator
    step (every event time: the plant's steps and every system's updates), for reading only.
    An exception raised by ``monitor``, ``step_monitor`` or ``progress`` reaches the caller as it
    is: it is the caller's, not the episode's, so it is never turned into an error record.
    """
    if seed is not None:  # one seed drives the episode and the sensor noise
        scenario = dataclasses.replace(scenario, run=dataclasses.replace(scenario.run, seed=seed),
                                       sensor=dataclasses.replace(scenario.sensor, seed=seed))
    scenario, draws = resolve_scenario(scenario)  # once: one resolved world for station, method, record
    T = scenario.run.simulation_time if simulation_time is None else simulation_time
    if not T > 0:
        raise ValueError(f"simulation_time must be > 0 s, got {T}")
    for path in (log_path, html_path):  # a bad output path is said now, not after the run
        if path is not None:
            check_output_path(path)
    meshcat = _loopback_meshcat() if html_path is not None else None
    diagram, station, controller, info = build_episode_diagram(scenario, method, meshcat)
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(0.0)
    view = EpisodeView.of(diagram, simulator.get_mutable_context(), station, controller, info)
    entry = get_method(method)
    finish = T if entry.finish_time is None else entry.finish_time(controller) + 0.5
    watch = EpisodeMonitor(view, entry, t_end=min(T, finish), stop_on_success=stop_on_success,
                           log=EpisodeLog() if log_path is not None else None, progress=progress,
                           monitor=monitor, step_monitor=step_monitor)
    simulator.set_monitor(watch)
    if meshcat is not None:
        meshcat.StartRecording(set_visualizations_while_recording=False)
    simulator.Initialize()
    if monitor is not None:
        monitor(0.0, view)
    wall0 = time.perf_counter()
    try:
        simulator.AdvanceTo(watch.t_end)
    except Exception as e:  # noqa: BLE001 — a failed step ends the episode in an error record
        if watch.user_error is None:
            watch.fail(failure_kind(e), e, float(view.context.get_time()))
    if watch.user_error is not None:  # the caller's callback raised: theirs to see, not a record
        raise watch.user_error  # (outside the handler: its own cause and traceback, as it was)
    wall = time.perf_counter() - wall0
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    record = episode_record(scenario, method, draws, watch.outcome(wall, finish <= T),
                            method_readout(view, entry), kinematics=view.evaluator.kinematics,
                            X_WG0=info.X_WG0)
    if meshcat is not None:
        write_text_atomic(html_path, replay_html(meshcat, record))  # titled with the episode
    if log_path is not None:
        p = scenario.controller
        watch.log.save(log_path, markers_rest=scenario.gel.marker_positions(),
                       bounds=p.alpha * np.array([p.e_n, p.e_s, p.delta0, p.d]), meta=record)
    return record


def _loopback_meshcat():
    from pydrake.geometry import Meshcat, MeshcatParams

    return Meshcat(MeshcatParams(host="localhost"))


@dataclasses.dataclass(frozen=True)
class EpisodeOutcome:
    """How the simulation of an episode ended (:meth:`EpisodeMonitor.outcome`): the evaluator's
    summary at its last sample, the simulated time t (s), the wall time (s), the failure
    (termination, message) or None, whether the run stopped at success, and whether the method's
    own finish time fell within the time limit."""

    summary: EvaluatorSummary
    t: float
    wall: float
    failure: Optional[tuple]
    stopped_at_success: bool
    finished: bool


class EpisodeMonitor:
    """The episode's ``Simulator`` monitor. At every evaluator sample instant (every
    ``MONITOR_PERIOD`` s and at ``t_end``) it reads the evaluator's summary, appends to the log,
    calls the user's monitor and the progress display, and ends the run (``ReachedTermination``)
    when the ground truth turns non-finite, when ``stop_on_success`` and the object is at its
    target, or when a tactile method reports DONE or FAULT."""

    def __init__(self, view: EpisodeView, entry, *, t_end: float, stop_on_success: bool, log=None,
                 progress=None, monitor=None, step_monitor=None):
        self.view, self.entry, self.t_end = view, entry, float(t_end)
        self.stop_on_success, self.log, self.progress, self.monitor = stop_on_success, log, progress, monitor
        self.step_monitor = step_monitor
        self.period = view.evaluator.period
        self.k = 1
        self.t = 0.0
        self.summary = EvaluatorSummary.from_vector(initial_accumulators(0))
        self.failure = None
        self.stopped_at_success = False
        self.user_error = None  # an exception raised by the caller's own monitor or progress callback

    def _user(self, callback, *args) -> None:
        """Calls the caller's callback; its exception is kept so that run_episode re-raises it
        as it is (the caller's bug, not the episode's record)."""
        try:
            callback(*args)
        except Exception as e:
            self.user_error = e
            raise

    def __call__(self, context) -> EventStatus:
        t = float(context.get_time())
        if self.step_monitor is not None:
            self._user(self.step_monitor, t, self.view)
        if t < min(self.k * self.period, self.t_end) - 1e-9:
            return EventStatus.Succeeded()
        while self.k * self.period <= t + 1e-9:
            self.k += 1
        v = self.view
        summary = v.evaluator.summary(v.evaluator_context)
        self.t = t
        if not np.isfinite(summary.progress):
            self.summary = dataclasses.replace(self.summary, progress=float("nan"))
            self.failure = ("nonfinite_state",
                            f"ground-truth progress is {summary.progress} at t = {t:.3f} s")
            return EventStatus.ReachedTermination(v.diagram, self.failure[1])
        self.summary = summary
        if self.log is not None:
            self.log.append(**_sample(v, self.entry.tactile, t, summary.progress))
        if self.monitor is not None:
            self._user(self.monitor, t, v)
        if self.progress is not None:
            self._user(self.progress, t, self.t_end, summary.progress)
        if self.stop_on_success and summary.t_above is not None:
            self.stopped_at_success = True
            return EventStatus.ReachedTermination(v.diagram, "success")
        if self.entry.tactile:
            stage = int(v.controller.GetOutputPort("stage").Eval(v.controller_context)[0])
            if stage in (Stage.DONE, Stage.FAULT):
                return EventStatus.ReachedTermination(v.diagram, Stage(stage).name.lower())
        return EventStatus.Succeeded()

    def fail(self, kind: str, error: BaseException, t: float):
        """Records a simulation that raised ``error`` at ``t``."""
        cause = error.__cause__ if isinstance(error, MethodError) and error.__cause__ else error
        self.failure, self.t = (kind, f"{type(cause).__name__}: {cause}"), t

    def outcome(self, wall: float, finished: bool) -> EpisodeOutcome:
        return EpisodeOutcome(self.summary, self.t, wall, self.failure, self.stopped_at_success, finished)


@dataclasses.dataclass(frozen=True)
class MethodReadout:
    """What the record takes from the method and the station at the end: the commanded pose
    (4×4), and for a tactile method its cycles, termination code, fault message and articulation
    estimate (None otherwise); the differential-IK periods that held the arm (None if the state
    cannot be evaluated), the push perturbation's start time (s; None: none or never reached,
    ``has_push``: whether there is one), the impedance null-space damping used (N·m·s/rad)."""

    X_WG_command: np.ndarray
    tactile: bool
    cycles: Optional[int] = None
    termination: int = 0
    fault: str = ""
    articulation: Optional[ArticulationEstimate] = None
    ik_holds: Optional[int] = None
    has_push: bool = False
    push_time: Optional[float] = None
    impedance_nullspace_damping: Optional[float] = None


def method_readout(view: EpisodeView, entry) -> MethodReadout:
    """The :class:`MethodReadout` of a finished episode."""
    c, cc = view.controller, view.controller_context

    def out(name):
        return c.GetOutputPort(name).Eval(cc)

    fields = {"X_WG_command": out("X_WG_command").GetAsMatrix4(), "tactile": entry.tactile,
              "impedance_nullspace_damping": view.info.impedance_nullspace_damping}
    if entry.tactile:
        fields.update(cycles=int(out("cycles")[0]), termination=int(out("termination")[0]),
                      fault=c.fault_message(cc))
    if c.HasOutputPort("articulation"):
        fields["articulation"] = ArticulationEstimate.from_vector(out("articulation"))
    try:
        fields["ik_holds"] = int(view.station.GetOutputPort("diff_ik_status").Eval(view.station_context)[1])
    except Exception:  # noqa: BLE001 — a failed plant state cannot be evaluated any more
        fields["ik_holds"] = None
    if view.station.HasSubsystemNamed("handle_push"):
        push = view.station.GetSubsystemByName("handle_push")
        fields.update(has_push=True, push_time=push.start_time(push.GetMyContextFromRoot(view.context)))
    return MethodReadout(**fields)


def episode_record(scenario: Scenario, method: str, draws: dict, outcome: EpisodeOutcome,
                   readout: MethodReadout, *, kinematics: ObjectKinematics, X_WG0) -> dict:
    """The result record (README "Result record") of an episode: a function of the resolved
    scenario, the perturbation draws, the evaluator's summary and the run's outcome, and what the
    method and station show at the end."""
    s, failure = outcome.summary, outcome.failure
    q = s.progress  # at the last sample: the end of the run, or the last before a failure
    target = kinematics.target
    success = bool(failure is None and q >= target)
    finite_q = bool(np.isfinite(q))
    if failure is not None:
        termination = failure[0]
    elif readout.termination:
        termination = Termination(readout.termination).name.lower()
    elif outcome.stopped_at_success and success:
        termination = "success"
    elif readout.tactile:
        termination = "timeout"
    else:
        termination = "completed" if outcome.finished else "timeout"
    t, wall = outcome.t, outcome.wall
    record = {
        "scenario": scenario.name,
        "method": method,
        "seed": int(scenario.run.seed),
        "success": success,
        "sr_w": round(float(min(max(q, 0.0), target) / target), 4) if finite_q else None,
        "progress": round(float(q), 5) if finite_q else None,
        "target": round(float(target), 5),
        "joint_type": joint_type(scenario.object.kind),
        "unit": progress_unit(scenario.object.kind),
        "sim_time_s": round(t, 4),
        "wall_time_s": round(wall, 3),
        "rtf": round(t / wall, 3) if wall > 0 else None,
        "time_to_success_s": round(s.t_above, 3) if success and s.t_above is not None else None,
        "termination": termination,
        "cycles": readout.cycles,
        "max_slip_mm": round(1e3 * s.max_slip, 4),
        "max_twist_slip_deg": round(float(np.degrees(s.max_twist)), 4),
        "max_dN_mm": round(1e3 * s.max_dN, 4),
        "max_dS_mm": round(1e3 * s.max_dS, 4),
        "initial_contact": s.initial_contact(),
        "time_step": scenario.plant_config.time_step,
        "command_finite": bool(np.all(np.isfinite(readout.X_WG_command))),
    }
    if failure is not None:  # an error record: not a result, retried by a resumed suite
        record["error"] = failure[1]
    if readout.fault:
        record["fault"] = readout.fault
    if draws:
        draws = dict(draws)
        if readout.has_push:
            t_push = readout.push_time
            draws["push_time_s"] = None if t_push is None else round(t_push, 4)  # None: never reached
        record["perturbation"] = draws
    record.update(code_versions())
    record["scenario_hash"] = scenario_hash(scenario)
    record["ik_holds"] = readout.ik_holds
    if readout.articulation is not None:
        record["articulation"] = articulation_record(readout.articulation, kinematics, X_WG0)
    D_null = readout.impedance_nullspace_damping
    if D_null is not None and D_null != scenario.arm.impedance_nullspace_damping:
        record["impedance_nullspace_damping_used"] = D_null  # N·m·s/rad, lowered for stability
    return record


def failure_kind(error: BaseException) -> str:
    """``controller_error`` when the exception was raised inside a method's own callback (a
    :class:`~tacman_drake.schema.MethodError`, anywhere in its chain of causes), else
    ``simulator_error`` (the plant, SAP, geometry, a station system)."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, MethodError):
            return "controller_error"
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return "simulator_error"


def articulation_record(estimate: ArticulationEstimate, kinematics: ObjectKinematics, X_WG0) -> dict:
    """The method's articulation estimate with its error against ground truth (evaluator only):
    ``axis_error_deg`` (signed directions: the estimate must also get the sense of the motion),
    and for a hinge ``radius_error_mm`` (the grasp point's distance from the true axis) and
    ``kind_correct``."""
    out = estimate.to_record()
    truth = kinematics.joint_axis_W()
    if truth is None:
        return out
    kind, axis_W, point_W = truth
    out["true_kind"] = kind
    out["kind_correct"] = estimate.kind == kind
    if np.all(np.isfinite(estimate.axis_W)):
        out["axis_error_deg"] = round(float(np.degrees(axis_angle_error(estimate.axis_W, axis_W))), 3)
    if kind == "revolute":
        d = X_WG0.translation() - point_W
        radius = float(np.linalg.norm(d - (d @ axis_W) * axis_W))
        out["true_radius_mm"] = round(1e3 * radius, 2)
        if estimate.kind == "revolute":
            out["radius_error_mm"] = round(1e3 * (estimate.radius - radius), 2)
    return out


def _sample(view: EpisodeView, tactile: bool, t: float, q: float) -> dict:
    """One row of the :class:`EpisodeLog`."""
    def out(name):
        return view.controller.GetOutputPort(name).Eval(view.controller_context)

    markers = [view.station.GetOutputPort(f"markers_{side}").Eval(view.station_context).reshape(-1, 3)
               for side in ("left", "right")]
    return dict(
        t=t, q_object=q,
        stage=out("stage")[0] if tactile else -1,
        cycles=out("cycles")[0] if tactile else -1,
        constraints=out("constraints") if tactile else np.full(6, np.nan),
        X_WG_command=out("X_WG_command").GetAsMatrix4(),
        X_WG_measured=view.station.GetOutputPort("X_WG_measured").Eval(view.station_context).GetAsMatrix4(),
        markers_left=markers[0],
        markers_right=markers[1],
        grasp_force=out("grasp_force")[0],
    )


class StderrProgress:
    """A one-line progress display on stderr: sim time and joint position (``run_episode``'s
    ``progress``). :meth:`close` ends the line when the episode ended before its time cap
    (success, a stall), so what follows it starts on a line of its own."""

    def __init__(self, prefix: str):
        self._prefix = prefix
        self._last = 0.0
        self._open = False  # a line written and not yet ended

    def __call__(self, t, t_end, q):
        if t - self._last >= 0.5 or t >= t_end - 1e-9:
            self._last = t
            bar = int(30 * t / t_end)
            sys.stderr.write(f"\r{self._prefix} [{'#' * bar}{'.' * (30 - bar)}] "
                             f"t={t:5.2f}/{t_end:.2f} s  q={q:+.4f}")
            self._open = t < t_end - 1e-9
            if not self._open:
                sys.stderr.write("\n")
            sys.stderr.flush()

    def close(self) -> None:
        if self._open:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._open = False


def stderr_progress(prefix: str) -> StderrProgress:
    """A :class:`StderrProgress` for ``prefix`` (close it when the episode is over)."""
    return StderrProgress(prefix)
