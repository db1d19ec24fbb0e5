"""TacManController: the method of §III as a Drake LeafSystem.

It sees only what a real robot has — the two pads' marker positions, each pad's pose in the
gripper frame (finger opening), and the gripper's measured pose — and commands the gripper pose.
It never reads the object's state.

Cycle (Fig. 3): **grasp** (squeeze, wait for the gel to settle; C_0 is read before contact)
→ **calibrate** (record C_1 and the adaptive ε) → **execute** (step the command along the
preliminary direction r by ε·δ0 per tick, capped by a speed limit, until any constraint reaches
α × its bound) → **recover** (hold and let the contact settle; while it is still off, Kabsch over
both pads' correspondences, command T_r·T⁻¹ and settle again; until f_d is back under α·d/2)
→ execute … → **done** (travel budget, stalled, or contact lost) or **fault** (non-finite or
missing markers: the last safe command is held).

Frames: S pad sensor frame (x = inward normal), G gripper frame, W world. Contacts in G are
p_GM = X_GS·p_SM. Kabsch returns T with T·p_GM(now) ≈ p_GM(C_1); a world-fixed contact seen at
u in G is seen at X⁻¹·u after the gripper moves by X (G' = G·X), so the recovery motion is
X = T⁻¹ and the new command X_WG' = X_WG_cmd·T⁻¹.
"""

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from tacman_drake import contact
from tacman_drake.schema import CONSTRAINT_NAMES, Stage, Termination  # noqa: F401 (re-exported)
from tacman_drake.schema import method_callback
from tacman_drake.params import TacManParams  # noqa: F401 (re-exported: the controller's parameters)
from tacman_drake.state_codec import Array, ArrayList, Recent, Scalar, StateCodec, tuple_record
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

# Stage, Termination and CONSTRAINT_NAMES live in tacman_drake.schema (pydrake-free, one definition);
# what the tactile methods share (inputs, grasp, constraints, common outputs) in tacman_drake.tactile.


@dataclass
class _State:
    stage: int = int(Stage.GRASP)
    termination: int = int(Termination.RUNNING)
    X_WG_cmd: np.ndarray = field(default_factory=lambda: np.eye(4))  # 4×4, the emitted command
    X_WG_goal: np.ndarray = None  # 4×4, where the current recovery motion is heading
    t_stage: float = 0.0  # time the current stage/wait began
    p_SM0: list = None  # per pad (n, 3): C_0, read before contact
    p_GM1: np.ndarray = None  # (2n, 3): C_1 in G
    p_SM1: list = None  # per pad (n, 3): C_1 in S
    mask1: np.ndarray = None
    epsilon: float = float("nan")
    constraints: np.ndarray = field(default_factory=lambda: np.zeros(len(CONSTRAINT_NAMES)))
    cycles: int = 0
    recovery_iterations: int = 0
    travel: float = 0.0
    cycle_positions: list = field(default_factory=list)
    r_G: np.ndarray = None  # current execution direction in G (unit)
    fault: str = ""
    frames: "TactileFrames" = None
    # (at bound, f_d back under the resume level, lost) of the newest frame
    verdict: tuple = (False, False, False)
    force_scale: float = 1.0  # the squeeze, as a fraction of grasp_force (regulate_squeeze)
    t_squeeze: float = float("-inf")  # when it was last reduced


def state_codec(n_markers: int, params: TacManParams) -> StateCodec:
    """The layout of the controller's state vector (the ``state`` output) for ``n_markers``
    markers per pad: the :class:`_State` fields (``cycle_positions`` as the newest
    ``stall_cycles + 1`` of them, all the controller reads), ``fault`` kept apart as a string."""
    n = int(n_markers)
    return StateCodec(_State, [
        ("stage", Scalar("int")), ("termination", Scalar("int")),
        ("X_WG_cmd", Array((4, 4))), ("X_WG_goal", Array((4, 4), optional=True)),
        ("t_stage", Scalar()),
        ("p_SM0", ArrayList(2, (n, 3), optional=True)), ("p_GM1", Array((2 * n, 3), optional=True)),
        ("p_SM1", ArrayList(2, (n, 3), optional=True)), ("mask1", Array((2 * n,), bool, optional=True)),
        ("epsilon", Scalar()), ("constraints", Array((len(CONSTRAINT_NAMES),))),
        ("cycles", Scalar("int")), ("recovery_iterations", Scalar("int")), ("travel", Scalar()),
        ("cycle_positions", Recent(max(2, params.stall_cycles + 1), (3,))),
        ("r_G", Array((3,), optional=True)), ("frames", FramesField(n)),
        ("verdict", tuple_record(("at_bound", "fd_ok", "lost"), [Scalar("bool")] * 3)),
        ("force_scale", Scalar()), ("t_squeeze", Scalar()),
    ])


@document_ports()
class TacManController(TactileMethod):
    """Tac-Man: tactile-informed, prior-free manipulation of articulated objects.

    {ports}

    - ``markers_*``: p_SM of the pad's markers (3·n, metres, sensor frame S).
    - ``X_GS_*``: the pads' sensor frames in G; ``X_WG_measured``: the gripper's measured pose.
    - ``frame_stamp_*``: [t_capture (s), sequence number] of the frame on ``markers_*``. A frame is
      new when its sequence number is higher than any seen: the constraints are evaluated on new
      frames only (a repeated, dropped or late frame is no new frame, never a fault); a pad with no
      new frame for ``stale_periods`` measured frame periods is stale. Unconnected: the ideal
      sensor, a new frame every tick (see :func:`tacman_drake.tactile.read_frame_stamps`).
    - ``X_WG_command``: the commanded gripper pose (state: no direct feedthrough).
    - ``grasp_force``: commanded squeeze per pad, N: ``grasp_force`` ramped in, reduced during the
      grasp stage when ΔN passes ``grasp_dN_limit`` (:func:`tacman_drake.tactile.regulate_squeeze`).
    - ``stage``: :class:`Stage` as a float; ``termination``: :class:`Termination`.
    - ``constraints``: [ΔN_max, ΔS_max, f_s, f_d, ε, contact count] (m, m, –, m, m, –).
    - ``cycles``: completed execution–recovery cycles.
    - ``state``: the controller's whole working state as one vector (laid out by
      :func:`state_codec`; log it with a ``VectorLogSink``).

    Inputs and outputs are declared by :class:`~tacman_drake.tactile.TactileMethod`. All outputs
    depend only on the controller's state, updated every ``params.period``. The grasp:
    ``grasp_force`` (N per pad) ramps in over ``ramp_time`` (s); C_1 is recorded ``settle_time``
    (s) after the ramp.
    """

    def __init__(self, params: Optional[TacManParams] = None, *, grasp_force: float = 16.0,
                 ramp_time: float = 0.2, settle_time: float = 0.4, n_markers: int = 49):
        params = params or TacManParams()
        params.validate()
        super().__init__(_State(), state_codec(n_markers, params), grasp_force=grasp_force,
                         ramp_time=ramp_time, settle_time=settle_time, n_markers=n_markers)
        self._p = params
        r = np.asarray(self._p.direction_G, dtype=float)
        self._r = r / np.linalg.norm(r)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._p.period, 0.0, self._update)

    @classmethod
    def from_scenario(cls, scenario) -> "TacManController":
        """The controller a scenario describes: its ``controller`` bounds and gains, its grasp
        (force, ramp, settle) and its gel's marker count, with the scenario's perturbations
        resolved as the station built from it resolves them (what ``build_episode_diagram``
        plugs in)."""
        scenario, kwargs = scenario_method_arguments(scenario)
        return cls(scenario.controller, **kwargs)

    @property
    def params(self) -> TacManParams:
        return self._p

    HAS_CYCLES = True

    # -- state helpers -----------------------------------------------------------------------
    @staticmethod
    def _to_G(p_SM, X_GS) -> np.ndarray:
        return markers_in_G(p_SM, X_GS)

    # -- events --------------------------------------------------------------------------------
    @method_callback
    def _initialize(self, context, state):
        s = initial_tactile_state(_State(), self._ports, context, self._n, "TacManController",
                                  allow_missing=True)
        s.frames = TactileFrames()
        self._store(state, s)

    @method_callback
    def _update(self, context, state):
        if self._stage(context) in (Stage.DONE, Stage.FAULT):
            return  # latched: the held command stays
        s = self._load(context)
        t = context.get_time()
        p = self._p
        try:
            p_SM, X_GS, X_WG, new = read_new_frames(s.frames, self._ports, context, self._n, p.period)
        except ValueError as e:
            s.stage, s.termination, s.fault = int(Stage.FAULT), int(Termination.FAULT_MARKERS), str(e)
            self._store(state, s)
            return
        if s.stage in (Stage.EXECUTE, Stage.RECOVER):
            stale = s.frames.stale_message(t, p.stale_periods, p.stale_timeout)
            if stale:
                s.stage, s.termination, s.fault = int(Stage.FAULT), int(Termination.SENSOR_STALE), stale
                self._store(state, s)
                return

        if s.stage == Stage.GRASP:
            if new:
                regulate_squeeze(s, p_SM, t, self._grasp.ramp_time, p)
            if grasp_settled(s, t, self._grasp.ramp_time, self._settle_time):
                s.stage, s.t_stage = int(Stage.CALIBRATE), t
        calibrated = s.stage == Stage.CALIBRATE  # evaluated below whether or not a frame is new
        if calibrated:
            try:
                eps = calibrated_epsilon(p_SM, p)
            except ValueError as e:
                s.stage, s.termination, s.fault = (int(Stage.FAULT), int(Termination.FAULT_CALIBRATION),
                                                   f"calibration: {e}")
                self._store(state, s)
                return
            s.epsilon = eps
            s.p_GM1 = self._to_G(p_SM, X_GS)
            s.p_SM1 = [m.copy() for m in p_SM]
            s.mask1 = np.concatenate([contact.contact_mask(m, eps) for m in p_SM])
            s.X_WG_cmd = X_WG.GetAsMatrix4()  # T_1: hold where the grasp settled
            s.cycle_positions = [X_WG.translation().copy()]
            s.r_G = self._r.copy()
            s.stage, s.t_stage = int(Stage.EXECUTE), t

        if s.stage in (Stage.EXECUTE, Stage.RECOVER):
            if new or calibrated:
                s.verdict = self._evaluate(s, p_SM, X_GS)
            at_bound, fd_ok, lost = s.verdict
            if lost:
                s.stage, s.termination = int(Stage.DONE), int(Termination.CONTACT_LOST)
            elif s.stage == Stage.EXECUTE:
                if at_bound:  # stop, let the contact settle, then measure again before Kabsch
                    s.stage, s.recovery_iterations, s.t_stage = int(Stage.RECOVER), 0, t
                else:
                    ramp = min(1.0, (t - s.t_stage + p.period) / p.speed_ramp_time) \
                        if p.speed_ramp_time > 0 else 1.0
                    scale = p.delta0 if p.increment_scale is None else p.increment_scale
                    step = ramp * min(p.max_speed * p.period, scale * s.epsilon)
                    X_cmd = RigidTransform(s.X_WG_cmd) @ RigidTransform(step * s.r_G)
                    s.X_WG_cmd = X_cmd.GetAsMatrix4()
                    s.travel += step
                    if s.travel >= p.travel_budget:
                        s.stage, s.termination = int(Stage.DONE), int(Termination.TRAVEL_BUDGET)
            elif s.X_WG_goal is not None:  # RECOVER, gliding to the Kabsch pose
                if self._glide(s):
                    s.X_WG_goal, s.t_stage = None, t
            elif t - s.t_stage >= p.recover_settle_time - 1e-9 and self._settled_frame(s):
                # RECOVER, settled, and a frame that shows the settled contact: check again
                if fd_ok and not at_bound or s.recovery_iterations >= p.max_recovery_iterations:
                    self._end_cycle(s, X_WG, t)
                else:
                    self._recover(s, p_SM, X_GS, t)
        self._store(state, s)

    def _settled_frame(self, s: _State) -> bool:
        """Whether both pads' newest frames were captured ``recover_settle_time`` after the hold
        began, less one frame period (on the ideal sensor the frame at the check is one period
        old, so the paper's check happens exactly when it did; a later frame is waited for)."""
        period = s.frames.period()
        period = period if np.isfinite(period) else 0.0
        return s.frames.t_capture >= s.t_stage + self._p.recover_settle_time - period - 1e-9

    def _evaluate(self, s: _State, p_SM, X_GS):
        """Updates s.constraints; returns (any constraint at α·bound, f_d back under the resume
        level, contact lost)."""
        p = self._p
        p_GM = self._to_G(p_SM, X_GS)
        masks, dN, dS, fs = contact_constraints(p_SM, s.p_SM0, s.epsilon)
        mask = np.concatenate(masks)
        fd, n_corr = contact.f_d(p_GM, mask, s.p_GM1, s.mask1)
        s.constraints = np.array([dN, dS, fs, fd, s.epsilon, float(mask.sum())])
        n = self._n  # (mask1's halves, as np.split(mask1, 2) gives them)
        per_pad = [int(np.sum(k & k1)) for k, k1 in zip(masks, (s.mask1[:n], s.mask1[n:]))]
        lost = min(per_pad) < p.min_correspondences
        at_bound = (dN >= p.alpha * p.e_n or dS >= p.alpha * p.e_s or fs >= p.alpha * p.delta0
                    or fd >= p.alpha * p.d)
        fd_ok = fd < p.resume_fraction * p.alpha * p.d
        return at_bound, fd_ok, lost

    def _recover(self, s: _State, p_SM, X_GS, t: float):
        k = np.concatenate([contact.contact_mask(m, s.epsilon) for m in p_SM]) & s.mask1
        tilt = self._p.tilt_from_normal
        try:
            T = contact.restoring_transform(self._to_G(p_SM, X_GS), s.p_GM1, k, p_SM if tilt else None,
                                            s.p_SM1 if tilt else None)
        except ValueError as e:  # < 3 correspondences: hold, and say why
            s.stage, s.termination, s.fault = int(Stage.FAULT), int(Termination.FAULT_FIT), f"recovery: {e}"
            return
        X_T = RigidTransform(RotationMatrix(T.R), T.t)
        s.X_WG_goal = (RigidTransform(s.X_WG_cmd) @ X_T.inverse()).GetAsMatrix4()
        s.recovery_iterations += 1
        s.t_stage = t
        if self._glide(s):
            s.X_WG_goal = None

    def _glide(self, s: _State) -> bool:
        """Moves the command one tick towards s.X_WG_goal within the recovery speed limits;
        True once it is there."""
        p = self._p
        X = RigidTransform(s.X_WG_cmd)
        X_delta = X.inverse() @ RigidTransform(s.X_WG_goal)
        dist = np.linalg.norm(X_delta.translation())
        aa = X_delta.rotation().ToAngleAxis()
        angle = abs(aa.angle())
        frac = min(1.0, p.recovery_speed * p.period / max(dist, 1e-12),
                   p.recovery_angular_speed * p.period / max(angle, 1e-12))
        if frac >= 1.0:
            s.X_WG_cmd = s.X_WG_goal.copy()
            return True
        step = RigidTransform(RotationMatrix(AngleAxis(frac * aa.angle(), aa.axis())),
                              frac * X_delta.translation())
        s.X_WG_cmd = (X @ step).GetAsMatrix4()
        return False

    def _end_cycle(self, s: _State, X_WG: RigidTransform, t: float):
        p = self._p
        s.cycles += 1
        s.cycle_positions.append(X_WG.translation().copy())
        if p.direction_adaptation > 0:
            chord_W = s.cycle_positions[-1] - s.cycle_positions[-2]
            if np.linalg.norm(chord_W) > p.direction_min_chord:
                chord_G = X_WG.rotation().inverse().multiply(chord_W / np.linalg.norm(chord_W))
                r = (1 - p.direction_adaptation) * s.r_G + p.direction_adaptation * chord_G
                s.r_G = r / np.linalg.norm(r)
        s.stage, s.t_stage = int(Stage.EXECUTE), t
        if len(s.cycle_positions) > p.stall_cycles:
            moved = np.linalg.norm(s.cycle_positions[-1] - s.cycle_positions[-1 - p.stall_cycles])
            if moved < p.stall_distance:
                s.stage, s.termination = int(Stage.DONE), int(Termination.STALLED)
        if s.cycles >= p.max_cycles:
            s.stage, s.termination = int(Stage.DONE), int(Termination.MAX_CYCLES)
