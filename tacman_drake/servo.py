"""TacManServo: Tac-Man as one continuous tactile servo, no execute/recover alternation.

The paper's method (tacman_drake.controller) steps, stops, and restores the contact, in small
quasi-static moves; §VI names velocity-based control as the way out. This system closes the same
loop continuously, at the sensor rate, on the same ports and the same §III constraints:

* **where the handle is.** Every tick the contact's deviation from the reference C_1 is fitted
  exactly as a recovery of the paper's method would (``contact.restoring_transform``: Kabsch over
  both pads' correspondences in G, with the normal-field roll), giving E = T⁻¹, the gripper motion
  that would restore C_1. X_WG* = X_WG·E is where the grasp frame *should* be: the handle's own
  grasp frame, measured by proprioception and touch alone.
* **feed-forward.** The handle's local motion is the change of X_WG* over a short window: its
  direction, taken in the handle's own frame at the middle of the window (on an arc, the
  tangent there, which a frame turning with the handle sees unchanged), steers the pull r; its
  curvature, the rotation per distance travelled (κ, rad/m), turns the gripper with its own pull
  (ω = κ·v), so that a pull that speeds up or stops turns the gripper at once, not a window
  later.
* **feedback.** The command's body twist adds K_R·log(R_E) (rotation) and K_t·(t_E)⊥ (the
  translation error across r): the contact is driven back to C_1 in every direction but the
  pull's own, whose shear is the force that moves the handle and is what a load needs
  (so a door whose weight closes it is held, not released as a recovery to the unloaded
  C_1 would).
* **speed.** v = v_max·g(c), c the largest of ΔN_max/αe_n, ΔS_max/αe_s, f_s/αδ0 and the
  cross-pull deviation f_d⊥/αd, each as the share of the margin its calibrated level left: full
  speed while c ≤ ``schedule_start``, falling linearly to 0 at the α-bound. The speed follows the
  schedule through a first-order lag and changes by at most ``max_acceleration``, except that a
  constraint at its bound (c ≥ 1) stops the pull within the tick, as it ends an execution step of
  the paper's method (a drawer reaching its end stop at speed). The first pull from rest reaches
  ``max_speed`` no sooner than one velocity window after the calibration (the window — four loop
  delays through a camera — is what its rate estimates and look-ahead need; on the ideal sensor
  the acceleration cap is the slower, so this binds only through a camera).
* **stops by itself**: ``handle_stopped`` when X_WG* moved less than ``stop_distance`` over
  ``stop_window`` after it had started moving (end of travel: the shear rises, the speed falls, the
  handle stays), or never started within ``start_timeout``; ``reach_limit`` when the measured
  grasp frame lags its command by more than ``reach_error`` / ``reach_angle`` for ``reach_time``
  (differential IK holding at a joint or reach limit); ``contact_lost``; ``travel_budget``.

It also publishes a running **articulation estimate** (tacman_drake.articulation) fitted to the
X_WG* samples: prismatic axis, hinge axis and radius, or "other", with uncertainties.

Prior-free: it reads only the tactile ports, the pads' poses in G and the gripper's measured pose.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from tacman_drake import articulation, contact, path_motion
from tacman_drake.frames import PoseHistory
from tacman_drake.params import ServoParams, TacManParams  # noqa: F401 (ServoParams re-exported)
from tacman_drake.schema import CONSTRAINT_NAMES, Stage, Termination, method_callback
from tacman_drake.state_codec import Array, ArrayList, Scalar, StateCodec, tuple_record
from tacman_drake.tactile import (
    FramesField,
    TactileFrames,
    TactileMethod,
    calibrated_epsilon,
    contact_constraints,
    document_ports,
    grasp_settled,
    initial_tactile_state,
    markers_in_G,
    read_new_frames,
    regulate_squeeze,
    scenario_method_arguments,
)

POSE_HORIZON = 0.5
"""s: how far back the servo keeps its measured gripper poses, to pair a frame with the pose at
its capture time (frames older than this are paired with the oldest pose kept)."""
VELOCITY_HORIZON = 0.5
"""s: the longest velocity window the servo keeps frames for (its ring of X_WG* samples)."""

SERVO_STATE_NAMES = ("speed", "schedule_c", "handle_speed", "f_d_perp", "pull_shear", "tracking_error",
                     "rotation_error", "cross_error")
"""The ``servo_state`` port: commanded speed along r (m/s), the constraint ratio c that scheduled
it, the measured speed of X_WG* (m/s), the cross-pull deviation f_d⊥ (m), the pull's shear
−t_E·r (m), the command-to-measured distance of G (m), the angle of the contact's rotation error
R_E (rad) and the size of its translation error across the pull (m)."""


@dataclass
class _ServoState:
    stage: int = int(Stage.GRASP)
    termination: int = int(Termination.RUNNING)
    X_WG_cmd: np.ndarray = field(default_factory=lambda: np.eye(4))
    poses: Optional[PoseHistory] = None  # the measured X_WG of the last ``pose_horizon`` seconds
    fit: Optional[tuple] = None  # the newest frame's (fd_perp, c, R_E, pull, t_perp, v_W, u_H, c_rate)
    kappa_W: np.ndarray = field(default_factory=lambda: np.zeros(3))  # rotation per distance, rad/m
    t_fit: float = float("nan")  # capture time of the newest fitted frame
    t_arrival: float = float("nan")  # the tick at which it arrived
    arrival_age: float = 0.0  # running mean of a new frame's age on arrival, s
    arrival_interval: float = 0.0  # running mean of the time between new frames, s
    p_SM0: list = None
    p_SM1: list = None
    p_GM1: np.ndarray = None
    mask1: np.ndarray = None
    epsilon: float = float("nan")
    level1: np.ndarray = None  # ΔN_max, ΔS_max, f_s, f_d⊥ at calibration
    r_G: np.ndarray = None
    speed: float = 0.0
    t_start: float = 0.0
    travel: float = 0.0
    constraints: np.ndarray = field(default_factory=lambda: np.zeros(len(CONSTRAINT_NAMES)))
    servo: np.ndarray = field(default_factory=lambda: np.zeros(len(SERVO_STATE_NAMES)))
    star_t: np.ndarray = None  # ring of recent X_WG* (times, 4×4 poses)
    star_X: np.ndarray = None
    star_c: np.ndarray = None  # the schedule's c of the same frames
    p_start: np.ndarray = None
    t_moving: float = float("nan")  # when the handle first counted as moving
    stop_t: np.ndarray = None  # X_WG* positions sampled every period for the stop test
    stop_p: np.ndarray = None
    t_lag: float = float("nan")  # since when G has lagged its command past the reach bound
    art_R: np.ndarray = None
    art_p: np.ndarray = None
    art_n: int = 0
    fault: str = ""
    frames: TactileFrames = field(default_factory=TactileFrames)
    force_scale: float = 1.0  # the squeeze, as a fraction of grasp_force (regulate_squeeze)
    t_squeeze: float = float("-inf")  # when it was last reduced



def servo_state_codec(n_markers: int, params: ServoParams, *, window: int, stop_len: int,
                      pose_capacity: int) -> StateCodec:
    """The layout of the servo's state vector (the ``state`` output): the :class:`_ServoState`
    fields for ``n_markers`` markers per pad, its rings of ``window`` X_WG* frames, ``stop_len``
    stop-test samples, ``pose_capacity`` measured poses and ``params.articulation_max_samples``
    articulation samples; ``fault`` kept apart as a string."""
    n, m = int(n_markers), int(params.articulation_max_samples)
    fit = tuple_record(("fd_perp", "c", "R_E", "pull", "t_perp", "v_W", "u_H", "c_rate"),
                       [Scalar(), Scalar(), Array((3, 3)), Scalar(), Array((3,)), Array((3,)), Array((3,)),
                        Scalar()], optional=True)
    return StateCodec(_ServoState, [
        ("stage", Scalar("int")), ("termination", Scalar("int")), ("X_WG_cmd", Array((4, 4))),
        ("poses", PoseHistory.state_field(pose_capacity)), ("fit", fit), ("kappa_W", Array((3,))),
        ("t_fit", Scalar()), ("t_arrival", Scalar()), ("arrival_age", Scalar()),
        ("arrival_interval", Scalar()),
        ("p_SM0", ArrayList(2, (n, 3), optional=True)), ("p_SM1", ArrayList(2, (n, 3), optional=True)),
        ("p_GM1", Array((2 * n, 3), optional=True)), ("mask1", Array((2 * n,), bool, optional=True)),
        ("epsilon", Scalar()), ("level1", Array((4,), optional=True)), ("r_G", Array((3,), optional=True)),
        ("speed", Scalar()), ("t_start", Scalar()), ("travel", Scalar()),
        ("constraints", Array((len(CONSTRAINT_NAMES),))), ("servo", Array((len(SERVO_STATE_NAMES),))),
        ("star_t", Array((window,), optional=True)), ("star_X", Array((window, 4, 4), optional=True)),
        ("star_c", Array((window,), optional=True)), ("p_start", Array((3,), optional=True)),
        ("t_moving", Scalar()),
        ("stop_t", Array((stop_len,), optional=True)), ("stop_p", Array((stop_len, 3), optional=True)),
        ("t_lag", Scalar()),
        ("art_R", Array((m, 3, 3), optional=True)), ("art_p", Array((m, 3), optional=True)),
        ("art_n", Scalar("int")),
        ("frames", FramesField(n)), ("force_scale", Scalar()), ("t_squeeze", Scalar()),
    ])


def _push(ring: np.ndarray, value) -> None:
    """Drops a ring's oldest entry (index 0) and puts ``value`` last, in place: the values of
    ``np.roll(ring, -1)`` with its last entry replaced, without the new array."""
    ring[:-1] = ring[1:]
    ring[-1] = value


def _norm(x: np.ndarray) -> float:
    """``np.linalg.norm(x)`` of a float vector: numpy's own √(x·x) (x raveled), as a float."""
    x = x.ravel(order="K")
    return math.sqrt(x.dot(x))


def _clip(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` for a scalar (lo ≤ hi): the same value (NaN stays NaN)."""
    return float(min(max(x, lo), hi))


def _loop_delay(s: _ServoState) -> float:
    """The loop delay the stamps show, s: the newest frame's mean age on arrival plus half the
    mean interval between new frames (the mean age of the frame the servo acts on)."""
    return s.arrival_age + 0.5 * s.arrival_interval


def servo_scenario(scenario):
    """A copy of ``scenario`` whose arm path has the servo's null-space centring gain (other fields
    shared): the station the servo runs on."""
    gain = scenario.servo.joint_centering_gain
    if gain is None:
        return scenario
    return dataclasses.replace(scenario, arm=dataclasses.replace(scenario.arm, joint_centering_gain=gain))


@document_ports("articulation", "servo_state")
class TacManServo(TactileMethod):
    """Tac-Man as a continuous tactile servo (module docstring).

    {ports}

    Inputs and ``X_WG_command``, ``grasp_force``, ``stage``, ``constraints``, ``termination`` as
    :class:`~tacman_drake.tactile.TactileMethod` (``stage`` goes GRASP → EXECUTE → DONE or FAULT;
    there is no RECOVER). ``cycles`` is always 0 (no execute–recover cycles). ``grasp_force`` is
    recomputed whenever the time or the state changes (``GRASP_FORCE_TRACKS_TIME``), and like every
    output has no direct feedthrough.
    ``articulation``: :meth:`tacman_drake.articulation.ArticulationEstimate.as_vector`.
    ``servo_state``: :data:`SERVO_STATE_NAMES`. ``state``: the whole working state, laid out by
    :func:`servo_state_codec`. All outputs are state, updated every ``servo.period``;
    ``articulation`` is fitted to the state's X_WG* samples when it is read.
    """

    GRASP_FORCE_TRACKS_TIME = True

    def __init__(self, bounds: Optional[TacManParams] = None, params: Optional[ServoParams] = None, *,
                 grasp_force: float = 16.0, ramp_time: float = 0.2, settle_time: float = 0.4,
                 n_markers: int = 49):
        bounds = bounds or TacManParams()
        bounds.validate()
        params = params or ServoParams()
        params.validate()
        window = max(2, int(round(VELOCITY_HORIZON / params.period)) + 1)
        stop_len = max(2, int(round(params.stop_window / params.period)) + 1)
        pose_capacity = int(round(POSE_HORIZON / params.period)) + 2
        codec = servo_state_codec(n_markers, params, window=window, stop_len=stop_len,
                                  pose_capacity=pose_capacity)
        super().__init__(_ServoState(), codec, grasp_force=grasp_force, ramp_time=ramp_time,
                         settle_time=settle_time, n_markers=n_markers)
        self._b = bounds
        self._p = params
        r = np.asarray(self._b.direction_G, dtype=float)
        self._r = r / np.linalg.norm(r)
        self._limits = self._b.alpha * np.array([self._b.e_n, self._b.e_s, self._b.delta0, self._b.d])
        self._window, self._stop_len, self._pose_capacity = window, stop_len, pose_capacity
        self._art = (codec.slice("art_R"), codec.slice("art_p"), codec.slice("art_n").start)
        self.DeclareVectorOutputPort("articulation", articulation.PORT_SIZE, self._calc_articulation,
                                     prerequisites_of_calc=self._state_deps)
        self.declare_field_output("servo_state", "servo")
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._p.period, 0.0, self._update)

    @classmethod
    def from_scenario(cls, scenario) -> "TacManServo":
        """The servo a scenario describes: its ``controller`` bounds, its ``servo`` gains, its
        grasp (force, ramp, settle) and its gel's marker count, with the scenario's perturbations
        resolved as the station built from it resolves them (what ``build_episode_diagram``
        plugs in; the station for the servo is built from :func:`servo_scenario`)."""
        scenario, kwargs = scenario_method_arguments(scenario)
        return cls(scenario.controller, scenario.servo, **kwargs)

    @property
    def params(self) -> ServoParams:
        return self._p

    @property
    def bounds(self) -> TacManParams:
        return self._b

    def articulation_estimate(self, context) -> articulation.ArticulationEstimate:
        """The running articulation estimate: the fit to the X_WG* samples in the state (none
        before five)."""
        x = self._vector(context)
        sl_R, sl_p, i_n = self._art
        n = int(x[i_n])
        if n < 5 or not x[sl_R.start]:  # fewer than five samples (or none: the flag slot)
            return articulation.ArticulationEstimate()
        R = x[sl_R.start + 1:sl_R.stop].reshape(-1, 3, 3)[:n]
        p = x[sl_p.start + 1:sl_p.stop].reshape(-1, 3)[:n]
        return articulation.estimate_articulation(R, p)

    def _calc_articulation(self, context, output):
        output.SetFromVector(self.articulation_estimate(context).as_vector())

    # -- events --------------------------------------------------------------------------------
    @method_callback
    def _initialize(self, context, state):
        s = initial_tactile_state(_ServoState(), self._ports, context, self._n, "TacManServo",
                                  allow_missing=True)
        self._store(state, s)

    @method_callback
    def _update(self, context, state):
        if self._stage(context) in (Stage.DONE, Stage.FAULT):
            return
        s = self._load(context)
        t = context.get_time()
        try:
            p_SM, X_GS, X_WG, new = read_new_frames(s.frames, self._ports, context, self._n, self._p.period)
        except ValueError as e:
            s.stage, s.termination, s.fault = int(Stage.FAULT), int(Termination.FAULT_MARKERS), str(e)
            self._store(state, s)
            return
        if s.stage == Stage.EXECUTE:
            b = self._b
            stale = s.frames.stale_message(t, b.stale_periods, b.stale_timeout)
            if stale:
                s.stage, s.termination, s.fault = int(Stage.FAULT), int(Termination.SENSOR_STALE), stale
                self._store(state, s)
                return
        # Pair the frames with the pose measured at their capture time (the servo's own history).
        if s.poses is None:
            s.poses = PoseHistory(self._pose_capacity)
        s.poses.push(t, X_WG.GetAsMatrix4())
        if s.stage == Stage.GRASP and new:
            regulate_squeeze(s, p_SM, t, self._grasp.ramp_time, self._b)
        if s.stage == Stage.GRASP and grasp_settled(s, t, self._grasp.ramp_time, self._settle_time):
            self._calibrate(s, p_SM, X_GS, X_WG, t)
        elif s.stage == Stage.EXECUTE:
            if new or s.fit is None:
                t_cap = s.frames.t_capture
                if not self._fit(s, p_SM, X_GS, RigidTransform(s.poses.at(t_cap)), t_cap, t):
                    self._store(state, s)
                    return
            self._servo(s, X_WG, t)
        self._store(state, s)

    def _calibrate(self, s: _ServoState, p_SM, X_GS, X_WG, t):
        b = self._b
        try:
            eps = calibrated_epsilon(p_SM, b)
        except ValueError as e:
            s.stage, s.termination, s.fault = (int(Stage.FAULT), int(Termination.FAULT_CALIBRATION),
                                               f"calibration: {e}")
            return
        s.epsilon = eps
        masks, dN, dS, fs = contact_constraints(p_SM, s.p_SM0, eps)
        # The calibrated levels, capped so that every constraint keeps a margin to its bound.
        s.level1 = np.minimum([dN, dS, fs, 0.0], self._p.max_calibrated_level * self._limits)
        s.p_SM1 = [m.copy() for m in p_SM]
        s.p_GM1 = markers_in_G(p_SM, X_GS)
        s.mask1 = np.concatenate(masks)
        s.X_WG_cmd = X_WG.GetAsMatrix4()
        s.r_G = self._r.copy()
        s.t_start = t
        s.p_start = X_WG.translation().copy()
        s.star_t = np.full(self._window, np.nan)
        s.star_X = np.tile(np.eye(4), (self._window, 1, 1))
        s.star_c = np.zeros(self._window)
        s.stop_t = np.full(self._stop_len, np.nan)
        s.stop_p = np.zeros((self._stop_len, 3))
        m = self._p.articulation_max_samples
        s.art_R, s.art_p, s.art_n = np.zeros((m, 3, 3)), np.zeros((m, 3)), 0
        s.stage = int(Stage.EXECUTE)

    def _fit(self, s: _ServoState, p_SM, X_GS, X_WG_sample: RigidTransform, t_cap: float, t: float) -> bool:
        """A new frame (captured at ``t_cap``, the gripper then at ``X_WG_sample``): its
        constraints, the Kabsch fit of the contact's deviation, where the handle's grasp frame
        was (X_WG*), its motion. False if the episode ended (contact lost, fit failed)."""
        b, p = self._b, self._p
        p_GM = markers_in_G(p_SM, X_GS)
        masks, dN, dS, fs = contact_constraints(p_SM, s.p_SM0, s.epsilon)
        mask = np.concatenate(masks)
        fd, _ = contact.f_d(p_GM, mask, s.p_GM1, s.mask1)
        s.constraints = np.array([dN, dS, fs, fd, s.epsilon, float(mask.sum())])
        n = self._n  # (mask1's halves, as np.split(mask1, 2) gives them)
        per_pad = [int(np.sum(k & k1)) for k, k1 in zip(masks, (s.mask1[:n], s.mask1[n:]))]
        if min(per_pad) < b.min_correspondences:
            s.stage, s.termination = int(Stage.DONE), int(Termination.CONTACT_LOST)
            return False
        k = mask & s.mask1
        tilt = b.tilt_from_normal
        try:
            T = contact.restoring_transform(p_GM, s.p_GM1, k, p_SM if tilt else None,
                                            s.p_SM1 if tilt else None)
        except ValueError as e:  # < 3 correspondences: hold, and say why
            s.stage, s.termination, s.fault = int(Stage.FAULT), int(Termination.FAULT_FIT), f"servo fit: {e}"
            return False
        R_E = T.R.T  # E = T⁻¹: the gripper motion (in G) that restores C_1
        t_E = -R_E @ T.t
        r = s.r_G
        pull = -float(t_E @ r)  # how far G leads the contact along r: the pull's shear
        t_perp = t_E + pull * r
        D = p_GM[k] - s.p_GM1[k]
        fd_perp = float(contact.mean0(contact.row_norms(D - np.outer(D @ r, r))))
        # Speed from the constraints' distance to their α-bounds, as the share of the margin the
        # grasp left (the squeeze alone puts ΔN at ≈ 80 % of α·e_n).
        values = np.array([dN, dS, fs, fd_perp])
        c = float(np.max((values - s.level1) / (self._limits - s.level1)))
        # The loop delay it sees: the mean age of the newest frame over time, i.e. its age on
        # arrival plus half the interval between new frames (running means over ``delay_window``).
        a = min(1.0, p.period / p.delay_window)
        if np.isfinite(s.t_fit):
            s.arrival_age = (1 - a) * s.arrival_age + a * (t - t_cap)
            s.arrival_interval = (1 - a) * s.arrival_interval + a * (t - s.t_arrival)
        else:
            s.arrival_age, s.arrival_interval = t - t_cap, p.period
        s.t_arrival = t
        s.t_fit = t_cap

        # Where the handle's grasp frame was at the capture, and how it moves.
        X_star = X_WG_sample @ RigidTransform(RotationMatrix(R_E), t_E)
        _push(s.star_t, t_cap)
        _push(s.star_X, X_star.GetAsMatrix4())
        _push(s.star_c, c)
        # The handle's motion and c's rate over the velocity window (once per frame: between
        # frames the ring does not change); a rate over two noisy frames a few ms apart is mostly
        # the tracker's noise.
        v_W, u_H, c_rate = np.zeros(3), np.zeros(3), 0.0
        j = self._window_start(s)
        if j is not None:
            span = s.star_t[-1] - s.star_t[j]
            v_W = (s.star_X[-1, :3, 3] - s.star_X[j, :3, 3]) / span
            c_rate = float((s.star_c[-1] - s.star_c[j]) / span)
            # The chord's direction in the handle's frame at the window's middle: on an arc, the
            # tangent there, with no lag from the turn over the window (the chord in the frame
            # of now lags by half of it, κ·v·window/2: 2.4° for a 0.5 m door at 0.1 m/s through
            # a camera's 0.42 s window, which the cross-pull feedback must then take out).
            u_H = path_motion.chord_direction_mid(s.star_X[j], s.star_X[-1])
        # The path's curvature over its last ``curvature_distance`` (held while the handle has
        # not travelled that far within the ring's horizon).
        d = s.star_X[:, :3, 3] - s.star_X[-1, :3, 3]
        far = np.flatnonzero(np.isfinite(s.star_t)
                             & (np.einsum("ij,ij->i", d, d) >= p.curvature_distance ** 2))
        if far.size:
            s.kappa_W = path_motion.path_curvature(s.star_X[int(far[-1])], s.star_X[-1])
        s.fit = (fd_perp, c, R_E, pull, t_perp, v_W, u_H, c_rate)
        self._record_motion(s, X_star, t)  # may end the episode (handle stopped): this tick's step still runs
        return True

    def _velocity_window(self, s: _ServoState) -> float:
        """The velocity window, s: ``velocity_window``, or ``velocity_window_delays`` loop delays
        (as the stamps show them) when that is longer."""
        p = self._p
        return max(p.velocity_window, p.velocity_window_delays * _loop_delay(s))

    def _window_start(self, s: _ServoState):
        """Index of the oldest frame in the velocity window, or None while the frames do not
        span it yet. The window is ``velocity_window``, or ``velocity_window_delays`` times the
        loop delay the stamps show (mean age on arrival plus half the interval between new
        frames) when that is longer: a rate estimated over a window shorter than a few loop
        delays feeds the loop's own delayed motion back as feed-forward (measured: 40 ms late
        frames at 100 Hz swing the door to and fro until the contact is lost)."""
        window = self._velocity_window(s)
        ts = s.star_t
        old = np.flatnonzero(np.isfinite(ts) & (ts <= ts[-1] - window + 1e-9))
        return int(old[-1]) if old.size else None  # the newest frame at least a window old

    def _servo(self, s: _ServoState, X_WG: RigidTransform, t):
        """One control tick on the newest frame's fit: speed schedule and the command's twist."""
        b, p = self._b, self._p
        dt = p.period
        fd_perp, c, R_E, pull, t_perp, v_W, u_H, c_rate = s.fit
        r = s.r_G
        handle_speed = _norm(v_W)
        age = t - dt - s.t_fit  # how much older the frame is than one control period
        R_WC = s.X_WG_cmd[:3, :3]
        # r follows the handle's direction at the full rate from min_direction_speed on, and in
        # proportion from half of it (a threshold held a pull started off the path below it).
        steer = _clip(2.0 * handle_speed / p.min_direction_speed - 1.0, 0.0, 1.0)
        if steer > 0.0 and s.speed > 0:
            r_obs = u_H  # (in the handle's grasp frame, which G tracks)
            a = min(1.0, dt / p.direction_time_constant) * steer
            r = (1 - a) * r + a * r_obs
            s.r_G = r = r / _norm(r)

        # The arm's own limit: G lagging its command (a wrist near its singularity, differential IK
        # scaling the motion down) slows the pull too, so the arm gets through it.
        lag = X_WG.inverse() @ RigidTransform(s.X_WG_cmd)
        lag_dist = _norm(lag.translation())
        lag_angle = float(abs(lag.rotation().ToAngleAxis().angle()))
        c_arm = max(lag_dist / p.reach_error, lag_angle / p.reach_angle)
        # The schedule reads c where the frames will show it when this tick's command first shows
        # in them: the frame is ``age`` older than the loop was tuned for, and the command's effect
        # arrives as much later again (c extrapolated at its rate over the velocity window).
        c_sched = c + c_rate * 2.0 * max(0.0, age)
        g = _clip((1.0 - max(c_sched, c_arm)) / (1.0 - p.schedule_start), -p.back_off, 1.0)
        # On a curved path the contact must also be turned: cap the handle's turn rate κ·v.
        kappa = _norm(s.kappa_W)
        v_cap = p.max_speed if kappa * p.max_speed <= p.max_turn_rate else p.max_turn_rate / kappa
        dv = p.max_acceleration * dt
        change = (g * v_cap - s.speed) * min(1.0, dt / p.speed_time_constant)
        s.speed = float(s.speed + _clip(change, -dv, dv))
        # The first pull from rest: no faster than to the cap over one velocity window, while the
        # window (the loop's rate estimates, the look-ahead) is still filling.
        s.speed = min(s.speed, p.max_speed * max(0.0, t - s.t_start) / self._velocity_window(s))
        # A constraint at its α-bound stops the pull at once, as it ends an execution step; so does one
        # that, at its rate over the last frames, is there by now: the frame is ``age`` old, one
        # control period of which the loop was tuned with (the ideal sensor's frame).
        c_ahead = c + max(0.0, c_rate) * (max(0.0, age) + p.latency_ticks * dt)
        if c_ahead >= 1.0:
            s.speed = min(s.speed, max(g, 0.0) * v_cap)

        # The command's body twist: pull + feed-forward turn + feedback across the pull.
        rv_E = contact.matrix_to_rotvec(R_E)
        w = min(p.rotation_gain, p.rotation_gain_delay / max(_loop_delay(s), 1e-9)) * rv_E
        # Along r the pull's shear is left alone (it is the force that moves the handle), unless the
        # handle leads the gripper (a load that drives the motion, e.g. a door falling open): then
        # slowing down would only load the contact more, so G follows the handle's own speed (up to
        # the cap; fully once the lead reaches ``lead_band``) and takes the lead out at the
        # feedback rate.
        v_along = s.speed
        if c > 1.0 and pull > 0:  # over the bound by the pull's own shear: give the excess back
            v_along -= p.translation_gain * pull * min(1.0, c - 1.0)
        elif pull < 0:  # the handle leads: move with it at its own speed and close the lead
            lead = min(1.0, -pull / p.lead_band)  # (a share of the handle's speed, not a switch)
            v_along += lead * max(0.0, min(float(v_W @ (R_WC @ r)), v_cap) - v_along) \
                + p.translation_gain * -pull
        v = v_along * r + p.translation_gain * t_perp
        if p.feedforward_rotation:  # turn with the pull as the path does: ω = κ·v
            w = w + (R_WC.T @ s.kappa_W) * v_along
        wn = _norm(w)
        if wn > p.max_angular_speed:
            w *= p.max_angular_speed / wn
        if c_arm > 1.0:
            # The arm is not following: hold the command where it is; it may yet catch up.
            v, w = np.zeros(3), np.zeros(3)
            if not np.isfinite(s.t_lag):
                s.t_lag = t
            elif t - s.t_lag >= p.reach_time - 1e-9:
                s.stage, s.termination = int(Stage.DONE), int(Termination.REACH_LIMIT)
        else:
            s.t_lag = float("nan")
        step = RigidTransform(RotationMatrix(contact.rotvec_to_matrix(w * dt)), v * dt)
        s.X_WG_cmd = (RigidTransform(s.X_WG_cmd) @ step).GetAsMatrix4()
        s.travel += abs(s.speed) * dt
        s.servo = np.array([s.speed, c, handle_speed, fd_perp, pull, lag_dist, _norm(rv_E), _norm(t_perp)])

        if s.stage == Stage.EXECUTE and s.travel >= b.travel_budget:
            s.stage, s.termination = int(Stage.DONE), int(Termination.TRAVEL_BUDGET)

    def _record_motion(self, s: _ServoState, X_star: RigidTransform, t: float):
        """Articulation samples and the handle-stopped test, from X_WG*."""
        p = self._p
        p_star = X_star.translation()
        if s.art_n == 0 or _norm(p_star - s.art_p[s.art_n - 1]) >= p.articulation_spacing:
            if s.art_n == len(s.art_p):  # full: keep every other sample, spacing doubles
                s.art_R[: s.art_n // 2] = s.art_R[: s.art_n : 2][: s.art_n // 2]
                s.art_p[: s.art_n // 2] = s.art_p[: s.art_n : 2][: s.art_n // 2]
                s.art_n //= 2
            s.art_R[s.art_n], s.art_p[s.art_n] = X_star.rotation().matrix(), p_star
            s.art_n += 1
            # (the estimate is computed from these samples when the ``articulation`` output is read)
        _push(s.stop_t, t)
        _push(s.stop_p, p_star)
        if not np.isfinite(s.t_moving):
            if _norm(p_star - s.p_start) >= p.start_distance:
                s.t_moving = t
            elif t - s.t_start >= p.start_timeout:
                s.stage, s.termination = int(Stage.DONE), int(Termination.HANDLE_STOPPED)
            return
        if np.isfinite(s.stop_t[0]) and s.stop_t[0] >= s.t_moving:
            moved = _norm(s.stop_p[-1] - s.stop_p[0])
            if moved < p.stop_distance:
                s.stage, s.termination = int(Stage.DONE), int(Termination.HANDLE_STOPPED)
