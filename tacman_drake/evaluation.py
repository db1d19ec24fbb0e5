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
import zlib
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from scipy.spatial.transform import Rotation
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tacman_drake import contact
from tacman_drake.articulation import ArticulationEstimate, axis_angle_error
from tacman_drake.baselines import GraspForceRamp, PreplannedController
from tacman_drake.controller import TACTILE_INPUTS, Stage, TacManController, Termination
from tacman_drake.preprocess import TactilePreprocessor
from tacman_drake.gripper import reference_pad_body_name
from tacman_drake.impedance import impedance_scenario, make_impedance_pull
from tacman_drake.io import atomic_output, write_text_atomic
from tacman_drake.objects import ObjectKinematics, joint_type, progress_unit
from tacman_drake.perturb import apply_perturbations
from tacman_drake.priors import make_prior
from tacman_drake.replay import add_replay_visualizers, replay_html
from tacman_drake.scenario import Scenario, scenario_hash
from tacman_drake.schema import LOG_KEYS, METHODS  # noqa: F401 (METHODS re-exported)
from tacman_drake.servo import TacManServo, servo_scenario
from tacman_drake.station import MakeTacManStation, station_info

CONTACT_EPSILON = contact.SIM_EPSILON  # m: a marker counts as touching in the record from here
MONITOR_PERIOD = 0.05  # s: the evaluator samples ground truth, markers and the log this often
IMPEDANCE_PULL_DISTANCE = 1.2
"""m: how far the impedance baseline's equilibrium travels along its preliminary direction. The
same for every object (a prior-free method cannot know the stroke): longer than any suite
object's handle path (the longest playboard groove is 0.93 m, a 60° door arc ≤ 0.5 m), so a
straight pull is never cut short of what an object needs; the episode ends 0.5 s after it."""


def make_method(scenario: Scenario, method: str, X_WG0: RigidTransform):
    """The controller system of ``method`` for ``scenario``, starting from the grasp X_WG0.

    ``preplanned`` follows :func:`tacman_drake.priors.make_prior` of the object, corrupted by
    ``run.prior_xi_std`` (one draw per episode, seeded by ``run.seed`` and the scenario name) and
    ``run.prior_radius_scale``, its whole path turned about the initial grasp point by
    ``run.prior_turn_G`` (what ``perturb.direction_deg`` sets).
    """
    grasp = GraspForceRamp(scenario.grasp.force, scenario.grasp.ramp_time)
    t_start = scenario.grasp.ramp_time + scenario.grasp.settle_time
    if method == "tacman":
        return TacManController(scenario.controller, grasp_force=scenario.grasp.force,
                                ramp_time=scenario.grasp.ramp_time, settle_time=scenario.grasp.settle_time,
                                n_markers=scenario.gel.marker_rows * scenario.gel.marker_cols)
    if method == "servo":
        return TacManServo(scenario.controller, scenario.servo, grasp_force=scenario.grasp.force,
                           ramp_time=scenario.grasp.ramp_time, settle_time=scenario.grasp.settle_time,
                           n_markers=scenario.gel.marker_rows * scenario.gel.marker_cols)
    if method == "preplanned":
        run = scenario.run
        prior = make_prior(scenario.object, xi_std=run.prior_xi_std,
                           radius_scale=run.prior_radius_scale,
                           rng=np.random.default_rng([run.seed, zlib.crc32(scenario.name.encode())]))
        X_HG = prior.X_WH(0.0).inverse() @ X_WG0
        path = (lambda s: prior.X_WH(s) @ X_HG)
        if any(run.prior_turn_G):  # the model misaligned like r: about p_WG0
            R_WG0 = X_WG0.rotation()
            R_G = Rotation.from_rotvec(run.prior_turn_G).as_matrix()
            R_W = RotationMatrix(R_WG0.matrix() @ R_G @ R_WG0.matrix().T)
            X_turn = (RigidTransform(X_WG0.translation()) @ RigidTransform(R_W)
                      @ RigidTransform(-X_WG0.translation()))
            path = (lambda s, f=path: X_turn @ f(s))
        return PreplannedController(path, prior.s_end, run.pull_speed / prior.handle_speed, t_start, grasp)
    if method == "impedance":
        return make_impedance_pull(scenario, X_WG0, distance=IMPEDANCE_PULL_DISTANCE)
    raise ValueError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")


@functools.lru_cache(maxsize=1)
def _code_versions() -> dict:
    """The package's and Drake's versions and the git commit of the package's source tree
    ("unknown" outside a git checkout, e.g. an installed wheel; "+dirty" with uncommitted changes)."""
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
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        if out:
            commit = out + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return {"package_version": version("tacman-drake"), "drake_version": version("drake"), "git_commit": commit}


def _finite_max(values, default: float = 0.0) -> float:
    """The largest finite value (markers a tracker lost read NaN), or ``default`` if none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else default


def is_tactile(controller) -> bool:
    """True for the tactile methods (``tacman``, ``servo``): the systems with the tactile inputs
    and the stage / constraints / termination outputs."""
    return isinstance(controller, (TacManController, TacManServo))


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
    """The scenario the station is built from for ``method``: the same, but a torque-controlled arm
    for ``impedance`` and the servo's null-space centring gain for ``servo``."""
    if method == "impedance":
        return impedance_scenario(scenario)
    if method == "servo":
        return servo_scenario(scenario)
    return scenario


def build_episode_diagram(scenario: Scenario, method: str = "tacman", meshcat=None):
    """The station with ``method`` plugged in: (diagram, station, controller, StationInfo).

    The controller sees only the station's robot-side outputs (markers, X_GS, X_WG_measured).
    The scenario's ``perturb`` block is resolved first (:func:`apply_perturbations`), once, for
    both the station and the method (a resolved scenario resolves to itself).
    """
    scenario, _ = apply_perturbations(station_scenario(scenario, method))
    station = MakeTacManStation(scenario, meshcat)
    info = station_info(station)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    controller = builder.AddNamedSystem(method, make_method(scenario, method, info.X_WG0))
    builder.Connect(controller.GetOutputPort("X_WG_command"), station.GetInputPort("X_WG_command"))
    builder.Connect(controller.GetOutputPort("grasp_force"), station.GetInputPort("grasp_force"))
    if is_tactile(controller):
        source = {name: station.GetOutputPort(name) for name in TACTILE_INPUTS}
        if scenario.preprocess.enabled:  # the pre-processing step between the sensors and the method
            pre = builder.AddNamedSystem("tactile_preprocessor", TactilePreprocessor(
                scenario.gel.marker_rows * scenario.gel.marker_cols, scenario.preprocess.filter,
                period=scenario.preprocess.period, rest=scenario.gel.marker_positions(),
                grid=(scenario.gel.marker_rows, scenario.gel.marker_cols),
                shear_smoothing=scenario.preprocess.shear_smoothing,
                temporal_filter=scenario.preprocess.temporal_filter))
            for side in ("left", "right"):
                for kind in ("markers", "frame_stamp"):
                    name = f"{kind}_{side}"
                    builder.Connect(station.GetOutputPort(name), pre.GetInputPort(name))
                    source[name] = pre.GetOutputPort(name)
        for name in TACTILE_INPUTS:
            builder.Connect(source[name], controller.GetInputPort(name))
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


def run_episode(scenario: Scenario, method: str = "tacman", *, seed: Optional[int] = None,
                simulation_time: Optional[float] = None, progress=None,
                stop_on_success: bool = False, log_path=None, html_path=None,
                monitor: Optional[Callable[[float, EpisodeView], None]] = None) -> dict:
    """Runs one episode and returns the result record (see README "Result record").

    ``log_path``: save an :class:`EpisodeLog` (.npz). ``html_path``: save a self-contained
    Meshcat replay (Meshcat served on loopback only). ``monitor(t, view)``: called once at
    t = 0 (after ``Simulator.Initialize``) and after every monitor sample (every
    ``MONITOR_PERIOD`` s of simulated time), with an :class:`EpisodeView`.
    """
    if seed is not None:  # one seed drives the episode and the sensor noise
        scenario = dataclasses.replace(scenario, run=dataclasses.replace(scenario.run, seed=seed),
                                       sensor=dataclasses.replace(scenario.sensor, seed=seed))
    seed = scenario.run.seed
    scenario, draws = apply_perturbations(scenario)  # one resolved world for station, method, record
    T = scenario.run.simulation_time if simulation_time is None else simulation_time
    if not T > 0:
        raise ValueError(f"simulation_time must be > 0 s, got {T}")
    meshcat = None
    if html_path is not None:
        from pydrake.geometry import Meshcat, MeshcatParams

        meshcat = Meshcat(MeshcatParams(host="localhost"))
    diagram, station, controller, info = build_episode_diagram(scenario, method, meshcat)
    tactile = is_tactile(controller)

    context = diagram.CreateDefaultContext()
    station_context = station.GetMyContextFromRoot(context)
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    kinematics = ObjectKinematics(scenario.object)  # ground truth → progress, evaluator only

    def object_progress() -> float:
        return kinematics.progress(plant.GetPositions(plant_context, info.object_instance))

    pads = [plant.GetBodyByName(reference_pad_body_name(scenario.gel, side), info.gripper)
            for side in ("left", "right")]
    handle = plant.GetBodyByName("handle", info.object_instance)
    target = kinematics.target

    controller_context = controller.GetMyContextFromRoot(context)
    simulator = Simulator(diagram, context)
    simulator.set_target_realtime_rate(0.0)
    if meshcat is not None:
        meshcat.StartRecording(set_visualizations_while_recording=False)
    simulator.Initialize()
    view = EpisodeView(diagram, context, station, station_context, plant, plant_context, controller,
                       controller_context, info)
    if monitor is not None:
        monitor(0.0, view)
    marker_ports = [station.GetOutputPort(f"markers_{side}") for side in ("left", "right")]

    def markers():
        return [port.Eval(station_context).reshape(-1, 3) for port in marker_ports]

    C_0 = [m.copy() for m in markers()]  # before any contact, as the controller's reference
    log = EpisodeLog() if log_path is not None else None
    wall0 = time.perf_counter()
    t_settled = scenario.grasp.ramp_time + scenario.grasp.settle_time
    finish = controller.finish_time() + 0.5 if hasattr(controller, "finish_time") else T
    t_end = min(T, finish)
    initial_contact = None
    X_PH_ref = None  # per pad, the handle's pose in the pad once the grasp settled
    max_slip = max_twist = 0.0
    max_dN = max_dS = 0.0
    t_above = None  # since when the object has been at or past its target (None: it is not)
    failure = None  # (termination, message) of an episode the simulation could not finish
    q = float("nan")
    t = 0.0
    while t < t_end - 1e-9:
        t_next = min(t + MONITOR_PERIOD, t_end)
        try:
            simulator.AdvanceTo(t_next)
        except Exception as e:  # noqa: BLE001 — a failed step ends the episode in an error record
            failure = (_failure_kind(e, controller), f"{type(e).__name__}: {e}")
            t = float(context.get_time())
            break
        t = t_next
        q = object_progress()
        if not np.isfinite(q):
            failure = ("nonfinite_state", f"ground-truth progress is {q} at t = {t:.3f} s")
            break
        if q >= target:
            t_above = t if t_above is None else t_above
        else:
            t_above = None
        X_PHs = [plant.EvalBodyPoseInWorld(plant_context, pad).inverse()
                 @ plant.EvalBodyPoseInWorld(plant_context, handle) for pad in pads]
        m_now = markers()
        if initial_contact is None and t >= t_settled - 1e-9:
            ml, mr = m_now
            initial_contact = {
                "n_markers_left": int(np.sum(ml[:, 0] >= CONTACT_EPSILON)),
                "n_markers_right": int(np.sum(mr[:, 0] >= CONTACT_EPSILON)),
                "dN_max_mm": round(1e3 * max(_finite_max(ml[:, 0]), _finite_max(mr[:, 0])), 4),
            }
            X_PH_ref = X_PHs
        if X_PH_ref is not None:
            for X, X0 in zip(X_PHs, X_PH_ref):  # slip: the handle moving in each pad's frame P
                max_slip = max(max_slip, float(np.linalg.norm(X.translation()[1:] - X0.translation()[1:])))
                max_twist = max(max_twist, _twist_angle(X0.rotation().inverse() @ X.rotation()))
            for m, m0 in zip(m_now, C_0):  # what the sensors saw, after the grasp settled
                touching = contact.contact_mask(m, CONTACT_EPSILON)
                max_dN = max(max_dN, _finite_max(m[:, 0]))
                if np.any(touching):
                    max_dS = max(max_dS, _finite_max(contact.shear(m, m0)[touching]))
        if log is not None:
            log.append(**_sample(station, station_context, controller, controller_context, tactile,
                                 t, q, m_now))
        if monitor is not None:
            monitor(t, view)
        if progress is not None:
            progress(t, t_end, q)
        if stop_on_success and t_above is not None:
            break
        if tactile:
            stage = int(controller.GetOutputPort("stage").Eval(controller_context)[0])
            if stage in (Stage.DONE, Stage.FAULT):
                break
    wall = time.perf_counter() - wall0
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    if failure is None:
        q = object_progress()
    success = bool(failure is None and q >= target)
    time_to_success = t_above if success else None  # the final stretch at or past the target
    cycles = None
    if tactile:
        cycles = int(controller.GetOutputPort("cycles").Eval(controller_context)[0])
    code = int(controller.GetOutputPort("termination").Eval(controller_context)[0]) if tactile else 0
    if failure is not None:
        termination = failure[0]
    elif code:
        termination = Termination(code).name.lower()
    elif stop_on_success and success:
        termination = "success"
    elif tactile:
        termination = "timeout"
    else:
        termination = "completed" if finish <= T else "timeout"
    finite_q = bool(np.isfinite(q))
    X_cmd = controller.GetOutputPort("X_WG_command").Eval(controller_context).GetAsMatrix4()
    record = {
        "scenario": scenario.name,
        "method": method,
        "seed": int(seed),
        "success": success,
        "sr_w": round(float(min(max(q, 0.0), target) / target), 4) if finite_q else None,
        "progress": round(float(q), 5) if finite_q else None,
        "target": round(float(target), 5),
        "joint_type": joint_type(scenario.object.kind),
        "unit": progress_unit(scenario.object.kind),
        "sim_time_s": round(t, 4),
        "wall_time_s": round(wall, 3),
        "rtf": round(t / wall, 3) if wall > 0 else None,
        "time_to_success_s": None if time_to_success is None else round(time_to_success, 3),
        "termination": termination,
        "cycles": cycles,
        "max_slip_mm": round(1e3 * max_slip, 4),
        "max_twist_slip_deg": round(float(np.degrees(max_twist)), 4),
        "max_dN_mm": round(1e3 * max_dN, 4),
        "max_dS_mm": round(1e3 * max_dS, 4),
        "initial_contact": initial_contact,
        "time_step": scenario.plant_config.time_step,
        "command_finite": bool(np.all(np.isfinite(X_cmd))),
    }
    if failure is not None:  # an error record: not a result, retried by a resumed suite
        record["error"] = failure[1]
    if tactile:
        fault = controller.fault_message(controller_context) if hasattr(controller, "fault_message") else ""
        if fault:
            record["fault"] = fault
    if draws:
        if station.HasSubsystemNamed("handle_push"):
            push = station.GetSubsystemByName("handle_push")
            t_push = push.start_time(push.GetMyContextFromRoot(context))
            draws["push_time_s"] = None if t_push is None else round(t_push, 4)  # None: never reached
        record["perturbation"] = draws
    record.update(_code_versions())
    record["scenario_hash"] = scenario_hash(scenario)
    try:
        ik_status = station.GetOutputPort("diff_ik_status").Eval(station_context)
        record["ik_holds"] = int(ik_status[1])  # differential-IK periods that held the arm
    except Exception:  # noqa: BLE001 — a failed plant state cannot be evaluated any more
        record["ik_holds"] = None
    if controller.HasOutputPort("articulation"):
        estimate = ArticulationEstimate.from_vector(
            controller.GetOutputPort("articulation").Eval(controller_context))
        record["articulation"] = articulation_record(estimate, kinematics, info.X_WG0)
    D_null = info.impedance_nullspace_damping
    if D_null is not None and D_null != scenario.arm.impedance_nullspace_damping:
        record["impedance_nullspace_damping_used"] = D_null  # N·m·s/rad, lowered for stability
    if meshcat is not None:
        write_text_atomic(html_path, replay_html(meshcat, record))  # titled with the episode
    if log is not None:
        p = scenario.controller
        log.save(log_path, markers_rest=scenario.gel.marker_positions(),
                 bounds=p.alpha * np.array([p.e_n, p.e_s, p.delta0, p.d]), meta=record)
    return record


def _twist_angle(R) -> float:
    """|rotation about the pad normal x| of the relative rotation R (rad): the handle's twist
    in the grip (the in-plane tilts are the squeeze's, not slip)."""
    aa = R.ToAngleAxis()
    return abs(float(aa.axis()[0] * aa.angle()))


_METHOD_MODULES = ("controller", "servo", "baselines", "impedance", "contact", "articulation")


def _failure_kind(error: BaseException, controller) -> str:
    """``controller_error`` when the exception was raised inside a method's code (a tactile
    controller, a baseline, or the numerics they call), else ``simulator_error`` (the plant, SAP,
    geometry, a station system)."""
    import traceback

    here = Path(__file__).resolve()
    method_files = {str(here.with_name(f"{m}.py")) for m in _METHOD_MODULES}
    method_files.add(str(Path(sys.modules[type(controller).__module__].__file__).resolve()))
    for frame in traceback.extract_tb(error.__traceback__):
        if str(Path(frame.filename).resolve()) in method_files:
            return "controller_error"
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


def _sample(station, station_context, controller, controller_context, tactile, t, q, m_now) -> dict:
    def out(name):
        return controller.GetOutputPort(name).Eval(controller_context)

    return dict(
        t=t, q_object=q,
        stage=out("stage")[0] if tactile else -1,
        cycles=out("cycles")[0] if tactile else -1,
        constraints=out("constraints") if tactile else np.full(6, np.nan),
        X_WG_command=out("X_WG_command").GetAsMatrix4(),
        X_WG_measured=station.GetOutputPort("X_WG_measured").Eval(station_context).GetAsMatrix4(),
        markers_left=m_now[0],
        markers_right=m_now[1],
        grasp_force=out("grasp_force")[0],
    )


def stderr_progress(prefix: str):
    """A one-line progress display on stderr: sim time and joint position."""
    last = [0.0]

    def report(t, t_end, q):
        if t - last[0] >= 0.5 or t >= t_end - 1e-9:
            last[0] = t
            bar = int(30 * t / t_end)
            sys.stderr.write(f"\r{prefix} [{'#' * bar}{'.' * (30 - bar)}] t={t:5.2f}/{t_end:.2f} s  q={q:+.4f}")
            if t >= t_end - 1e-9:
                sys.stderr.write("\n")
            sys.stderr.flush()

    return report
