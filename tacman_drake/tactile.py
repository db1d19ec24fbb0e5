"""What the tactile methods share: the paper's controller (tacman_drake.controller) and the
continuous servo (tacman_drake.servo) read the same robot-side inputs and report on the same
outputs.

* **inputs** (:data:`TACTILE_INPUTS`, :func:`declare_tactile_inputs`): both pads' marker
  positions p_SM, each pad's pose X_GS in the gripper frame G, the gripper's measured pose, and
  the optional frame stamps; read and validated by :func:`read_tactile_inputs`, and as frame
  streams by :class:`TactileFrames` / :func:`read_new_frames` (only a frame with a new sequence
  number counts as new).
* **the grasp**: C_0 before contact (:func:`initial_tactile_state`), the squeeze regulation
  (:func:`regulate_squeeze`), the settle test (:func:`grasp_settled`) and the calibrated ε
  (:func:`calibrated_epsilon`).
* **the §III-C constraints** over the contact set (:func:`contact_constraints`), on markers in G
  (:func:`markers_in_G`).
* **the system**: :class:`TactileMethod`, the LeafSystem both methods derive from: it declares
  the inputs and the common outputs (``X_WG_command``, ``grasp_force``, ``stage``,
  ``constraints``, ``cycles``, ``termination``) from the method's abstract state.
"""

import operator

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from tacman_drake import contact
from tacman_drake.baselines import GraspForceRamp
from tacman_drake.frames import STAMP_SIZE, FrameClock
from tacman_drake.params import TacManParams
from tacman_drake.schema import Stage, Termination
from tacman_drake.state_codec import Array, Field, StateCodec, is_plain_array


class TactileFrames:
    """The tactile methods' view of the two frame streams: each pad's :class:`FrameClock` and its
    newest accepted frame (p_SM, X_GS). Only a frame with a higher sequence number than any seen
    replaces a pad's frame; a repeated or late (overtaken) frame changes nothing."""

    __slots__ = ("clocks", "p_SM", "X_GS")

    def __init__(self):
        self.clocks = [FrameClock(), FrameClock()]
        self.p_SM = [None, None]
        self.X_GS = [None, None]

    def accept(self, p_SM, X_GS, stamps, t: float) -> bool:
        """Feeds this tick's port values; True if either pad delivered a new frame."""
        new = False
        for k in range(2):
            if self.clocks[k].observe(stamps[k], t):
                # Copies: a port's value may be a view of Drake's cache, overwritten in place later.
                self.p_SM[k], self.X_GS[k] = np.array(p_SM[k], copy=True), RigidTransform(X_GS[k])
                new = True
        return new

    @property
    def t_capture(self) -> float:
        """The older of the two pads' newest capture times, s."""
        return min(c.t_capture for c in self.clocks)

    def period(self) -> float:
        """The frame period measured from the stamps (the slower pad's), s; NaN before two frames."""
        return max(c.period() for c in self.clocks)

    def stale_message(self, t: float, stale_periods: float, min_timeout: float) -> str:
        """A message naming a pad that has gone stale at ``t``, or ``""``."""
        for side, clock in zip(("left", "right"), self.clocks):
            since = clock.stale(t, stale_periods, min_timeout)
            if since is not None:
                return (f"markers_{side}: no new frame for {since:.3f} s (last sequence number "
                        f"{clock.seq:.0f}, frame period {1e3 * clock.period():.1f} ms): "
                        "the pad stopped publishing")
        return ""


_CLOCK_FIELDS = FrameClock.__slots__  # seq, t_capture, t_arrival, first_seq, first_t, n_new
_clock_values = operator.attrgetter(*_CLOCK_FIELDS)  # a clock's fields, as a tuple
_clock_times = operator.attrgetter(*(name for name in _CLOCK_FIELDS if name != "n_new"))  # its floats


class FramesField(Field):
    """:class:`TactileFrames` in a state vector (:mod:`tacman_drake.state_codec`): each pad's
    clock (:data:`_CLOCK_FIELDS`) and its newest frame (p_SM (n, 3) and X_GS 4×4, each optional);
    the whole object optional (None before the method initialised)."""

    def __init__(self, n_markers: int):
        self._markers = Array((n_markers, 3), optional=True)
        self._pose = Array((4, 4), optional=True)
        self._pad = len(_CLOCK_FIELDS) + self._markers.size + self._pose.size
        self.size = 1 + 2 * self._pad

    def put(self, value, out):
        if value is None:
            out[:] = 0.0
            return
        out[0] = 1.0  # (every other slot is written below)
        nc, nm = len(_CLOCK_FIELDS), self._markers.size
        for k in range(2):
            o = out[1 + k * self._pad:1 + (k + 1) * self._pad]
            clock = value.clocks[k]
            o[:nc] = _clock_values(clock)
            self._markers.put(value.p_SM[k], o[nc:nc + nm])
            X = value.X_GS[k]
            self._pose.put(None if X is None else X.GetAsMatrix4(), o[nc + nm:])

    def get(self, slots):
        if not slots[0]:
            return None
        f = TactileFrames()
        nc, nm = len(_CLOCK_FIELDS), self._markers.size
        for k in range(2):
            o = slots[1 + k * self._pad:1 + (k + 1) * self._pad]
            clock = f.clocks[k]
            for name, v in zip(_CLOCK_FIELDS, o[:nc].tolist()):
                setattr(clock, name, v)
            clock.n_new = int(clock.n_new)
            f.p_SM[k] = self._markers.get(o[nc:nc + nm])
            X = self._pose.get(o[nc + nm:])
            f.X_GS[k] = None if X is None else RigidTransform(X)
        return f

    def keeps(self, value) -> bool:
        # What get builds: TactileFrames of FrameClocks (float fields, an int count), float (n, 3)
        # marker arrays and RigidTransforms (each the object's own: TactileFrames.accept copies).
        if value is None:
            return True
        if type(value) is not TactileFrames or len(value.clocks) != 2:
            return False
        c0, c1 = value.clocks
        return (type(c0) is FrameClock and type(c1) is FrameClock
                and type(c0.n_new) is int and type(c1.n_new) is int
                and set(map(type, _clock_times(c0) + _clock_times(c1))) == {float}
                and all(m is None or is_plain_array(m, self._markers._shape) for m in value.p_SM)
                and all(X is None or type(X) is RigidTransform for X in value.X_GS))


def scenario_method_arguments(scenario) -> tuple:
    """(resolved scenario, the keyword arguments every tactile method takes from it): the grasp
    (``grasp.force`` N per pad, ``grasp.ramp_time`` s, ``grasp.settle_time`` s) and the gel's
    marker count, from ``scenario`` with its ``perturb`` block and sensor profile resolved
    (:func:`~tacman_drake.perturb.resolve_scenario`; a resolved scenario as it is), as the
    station built from the same scenario resolves it."""
    from tacman_drake.perturb import resolve_scenario

    scenario, _ = resolve_scenario(scenario)
    return scenario, dict(grasp_force=scenario.grasp.force, ramp_time=scenario.grasp.ramp_time,
                          settle_time=scenario.grasp.settle_time,
                          n_markers=scenario.gel.marker_rows * scenario.gel.marker_cols)


TACTILE_INPUTS = ("markers_left", "markers_right", "X_GS_left", "X_GS_right", "X_WG_measured",
                  "frame_stamp_left", "frame_stamp_right")
"""The tactile methods' input ports, in declaration order."""
OPTIONAL_INPUTS = ("frame_stamp_left", "frame_stamp_right")
"""Inputs a tactile method runs without (unconnected: the ideal sensor)."""
TACTILE_OUTPUTS = ("X_WG_command", "grasp_force", "stage", "constraints", "cycles", "termination", "state")
"""The outputs every tactile method declares first, in declaration order."""

PORTS_PLACEHOLDER = "{ports}"
"""The line of a tactile method's docstring that :func:`document_ports` replaces by its port block."""


def document_ports(*extra_outputs: str):
    """Class decorator of a :class:`TactileMethod`: writes the ``.. pydrake_system::`` port block of
    the class into its docstring, in place of the line ``{ports}``: the inputs
    (:data:`TACTILE_INPUTS`), the common outputs (:data:`TACTILE_OUTPUTS`) and ``extra_outputs``
    (the subclass's own, in declaration order). One list of ports, so no method's docstring can
    disagree with the base's."""
    def decorate(cls):
        lines = ([".. pydrake_system::", "", f"    name: {cls.__name__}", "    input_ports:"]
                 + [f"    - {p}" + (" (optional)" if p in OPTIONAL_INPUTS else "") for p in TACTILE_INPUTS]
                 + ["    output_ports:"] + [f"    - {p}" for p in TACTILE_OUTPUTS + extra_outputs])
        doc = cls.__doc__ or ""
        marker = next((ln for ln in doc.splitlines() if ln.strip() == PORTS_PLACEHOLDER), None)
        if marker is None:
            raise ValueError(f"{cls.__name__}'s docstring has no line {PORTS_PLACEHOLDER!r}")
        indent = marker[: len(marker) - len(marker.lstrip())]
        cls.__doc__ = doc.replace(marker, "\n".join((indent + ln).rstrip() for ln in lines), 1)
        return cls
    return decorate


def declare_tactile_inputs(system: LeafSystem, n_markers: int) -> dict:
    """Declares the tactile controllers' inputs on ``system`` — ``markers_left``, ``markers_right``
    (3·n each), ``X_GS_left``, ``X_GS_right``, ``X_WG_measured``, ``frame_stamp_left``,
    ``frame_stamp_right`` ([t_capture s, sequence], optional) — and returns them by name."""
    ports = {}
    for side in ("left", "right"):
        ports[f"markers_{side}"] = system.DeclareVectorInputPort(f"markers_{side}", 3 * n_markers)
    for side in ("left", "right"):
        ports[f"X_GS_{side}"] = system.DeclareAbstractInputPort(f"X_GS_{side}",
                                                                AbstractValue.Make(RigidTransform()))
    ports["X_WG_measured"] = system.DeclareAbstractInputPort("X_WG_measured",
                                                             AbstractValue.Make(RigidTransform()))
    for side in ("left", "right"):
        ports[f"frame_stamp_{side}"] = system.DeclareVectorInputPort(f"frame_stamp_{side}", STAMP_SIZE)
    return ports


def read_frame_stamps(ports: dict, context, period: float) -> list:
    """Both pads' stamps [t_capture, sequence]. An unconnected ``frame_stamp_*`` port is the ideal
    sensor sampled once per control tick: a new frame every tick, captured one ``period`` before
    it (what a sensor updating at the same instants as the controller delivers)."""
    t = context.get_time()
    out = []
    for side in ("left", "right"):
        port = ports[f"frame_stamp_{side}"]
        if port.HasValue(context):
            out.append(np.asarray(port.Eval(context), dtype=float))
        else:
            out.append(np.array([t - period, float(round(t / period))]))
    return out


def read_new_frames(frames: "TactileFrames", ports: dict, context, n_markers: int, period: float):
    """One tick of a tactile method's reading: the ports (:func:`read_tactile_inputs`, missing
    markers allowed) and the stamps (:func:`read_frame_stamps`) fed to ``frames``. Returns (p_SM
    per pad, X_GS per pad — both the newest accepted frames, not a late one —, X_WG, whether a
    pad delivered a new frame); ValueError names a bad input or stamp."""
    p_SM, X_GS, X_WG = read_tactile_inputs(ports, context, n_markers, allow_missing=True)
    new = frames.accept(p_SM, X_GS, read_frame_stamps(ports, context, period), context.get_time())
    return frames.p_SM, frames.X_GS, X_WG, new


def read_tactile_inputs(ports: dict, context, n_markers: int, *, allow_missing: bool = False):
    """(p_SM per pad (n, 3), X_GS per pad, X_WG) from the ports of :func:`declare_tactile_inputs`;
    raises ValueError naming the bad input (unconnected, wrong length, non-finite).

    ``allow_missing``: a marker with a non-finite coordinate is *missing* (a tracker lost it): its
    row is returned as NaN, which no contact mask admits (``contact.contact_mask``), so the
    method carries on with the rest; only a pad with no marker left is an error."""
    p_SM, X_GS = [], []
    for side in ("left", "right"):
        port = ports[f"markers_{side}"]
        if not port.HasValue(context):
            raise ValueError(f"markers_{side} is not connected")
        m = np.asarray(port.Eval(context), dtype=float)
        if m.shape != (3 * n_markers,):
            raise ValueError(f"markers_{side} has {m.size} entries, expected {3 * n_markers}")
        if not np.isfinite(m).all():
            if not allow_missing:
                raise ValueError(f"markers_{side} has {int(np.sum(~np.isfinite(m)))} non-finite entries")
            m = m.reshape(n_markers, 3).copy()
            missing = ~np.all(np.isfinite(m), axis=1)
            if np.all(missing):
                raise ValueError(f"markers_{side}: every marker is missing (non-finite)")
            m[missing] = np.nan
        p_SM.append(m.reshape(n_markers, 3))
        port = ports[f"X_GS_{side}"]
        if not port.HasValue(context):
            raise ValueError(f"X_GS_{side} is not connected")
        X = port.Eval(context)
        if not np.isfinite(X.GetAsMatrix4()).all():
            raise ValueError(f"X_GS_{side} is not finite")
        X_GS.append(X)
    X_WG = ports["X_WG_measured"].Eval(context)
    if not np.isfinite(X_WG.GetAsMatrix4()).all():
        raise ValueError(_POSE_NOT_FINITE)
    return p_SM, X_GS, X_WG


_POSE_NOT_FINITE = "X_WG_measured is not finite"


def initial_tactile_state(s, ports: dict, context, n_markers: int, who: str, *, allow_missing: bool = False):
    """Fills a tactile controller's initial state ``s`` (fields X_WG_cmd, p_SM0, stage,
    termination, fault): hold where the gripper is, and C_0, the reading before any contact — or
    FAULT_MARKERS naming the bad input. An unconnected X_WG_measured is a wiring error (nothing to
    hold): RuntimeError naming ``who``. ``allow_missing`` as :func:`read_tactile_inputs`."""
    port = ports["X_WG_measured"]
    if not port.HasValue(context):
        raise RuntimeError(f"{who}: X_WG_measured is not connected")
    s.X_WG_cmd = port.Eval(context).GetAsMatrix4()
    try:
        p_SM, _, _ = read_tactile_inputs(ports, context, n_markers, allow_missing=allow_missing)
        s.p_SM0 = [p.copy() for p in p_SM]
    except ValueError as e:
        s.stage, s.termination, s.fault = int(Stage.FAULT), int(Termination.FAULT_MARKERS), str(e)
    if not np.all(np.isfinite(s.X_WG_cmd)):
        # No pose to hold: the command stays non-finite rather than a made-up pose the arm would
        # drive to. The position-controlled station's ArmPoseCommander and the LCM station refuse
        # it and hold the arm.
        s.stage, s.termination = int(Stage.FAULT), int(Termination.FAULT_MARKERS)
        pose = ("X_WG_measured is not finite at initialization: no pose to hold, so X_WG_command "
                "is not finite either")
        s.fault = pose if s.fault in ("", _POSE_NOT_FINITE) else f"{s.fault}; {pose}"
    return s


def regulate_squeeze(s, p_SM, t: float, ramp_time: float, params: "TacManParams") -> None:
    """The grasp stage's squeeze regulation (``TacManParams.grasp_dN_limit``): once the ramp is
    done, a settling ΔN_max past grasp_dN_limit·α·e_n scales the squeeze (``s.force_scale``) by
    grasp_dN_target/(ΔN_max/α·e_n), at most down to grasp_min_force_fraction, and notes the time
    (``s.t_squeeze``). ``s`` needs ``p_SM0``, ``force_scale``, ``t_squeeze``."""
    p = params
    if t < ramp_time - 1e-9 or t - s.t_squeeze < p.grasp_regulation_wait - 1e-9 or s.p_SM0 is None:
        return
    # (np.fmax.reduce: np.nanmax's own arithmetic, without its all-NaN check: the 0 entry is never NaN)
    dN = max(float(np.fmax.reduce(np.concatenate([[0.0], m[:, 0] - m0[:, 0]])))
             for m, m0 in zip(p_SM, s.p_SM0))
    limit = p.alpha * p.e_n
    if dN > p.grasp_dN_limit * limit and s.force_scale > p.grasp_min_force_fraction + 1e-12:
        s.force_scale = max(p.grasp_min_force_fraction, s.force_scale * p.grasp_dN_target * limit / dN)
        s.t_squeeze = t


def grasp_settled(s, t: float, ramp_time: float, settle_time: float) -> bool:
    """The grasp counts as settled ``settle_time`` after the ramp and after the last squeeze
    reduction."""
    return t >= ramp_time + settle_time - 1e-9 and t - s.t_squeeze >= settle_time - 1e-9


def calibrated_epsilon(p_SM, params: "TacManParams") -> float:
    """The contact threshold ε at calibration: the smaller of the pads' adaptive ε (raises
    ValueError when a pad has no usable contact)."""
    return min(contact.adaptive_epsilon(m, fraction=params.epsilon_fraction, floor=params.epsilon_floor)
               for m in p_SM)


def markers_in_G(p_SM, X_GS) -> np.ndarray:
    """Both pads' markers stacked in G: p_GM = X_GS·p_SM, left pad first."""
    return np.concatenate([p @ X.rotation().matrix().T + X.translation() for p, X in zip(p_SM, X_GS)])


def contact_constraints(p_SM, p_SM0, epsilon: float):
    """The §III-C quantities of the current reading over its contact set: (masks per pad,
    ΔN_max, ΔS_max, f_s), each pad against its no-contact reference C_0 (m, m, –). A marker
    missing now (NaN) or in C_0 is in no contact set."""
    masks = [contact.contact_mask(m, epsilon) & np.isfinite(m0[:, 0]) for m, m0 in zip(p_SM, p_SM0)]
    dN = dS = fs = 0.0
    for m, m0, k in zip(p_SM, p_SM0, masks):
        a, b, c = contact.constraint_maxima(m, m0, k)  # f_e and f_s
        dN, dS = max(dN, a), max(dS, b)
        fs = max(fs, c)
    return masks, dN, dS, fs


@document_ports()
class TactileMethod(LeafSystem):
    """The base of the tactile methods (:class:`~tacman_drake.controller.TacManController`,
    :class:`~tacman_drake.servo.TacManServo`): the robot-side inputs, the method's state in the
    context and the outputs every tactile method reports.

    {ports}

    - ``markers_*``: p_SM of the pad's markers (3·n, metres, sensor frame S).
    - ``X_GS_*``: the pads' sensor frames in G; ``X_WG_measured``: the gripper's measured pose.
    - ``frame_stamp_*``: [t_capture (s), sequence number] of the frame on ``markers_*``
      (:class:`TactileFrames`); unconnected: the ideal sensor, a new frame every tick
      (:func:`read_frame_stamps`).
    - ``X_WG_command``: the commanded gripper pose.
    - ``grasp_force``: commanded squeeze per pad, N: ``grasp_force`` ramped in over ``ramp_time``,
      scaled by the state's ``force_scale`` (:func:`regulate_squeeze`).
    - ``stage``: :class:`~tacman_drake.schema.Stage` as a float; ``termination``:
      :class:`~tacman_drake.schema.Termination`.
    - ``constraints``: :data:`~tacman_drake.schema.CONSTRAINT_NAMES`.
    - ``cycles``: completed execute–recover cycles (0 for a method without them).
    - ``state``: the method's whole working state, one vector (the discrete state; its layout is
      :attr:`state_codec`: ``state_codec.slice(name)`` says where a field is, e.g. to read a
      ``VectorLogSink``'s log).

    The state lives in the context: a discrete state vector laid out by the subclass's
    :class:`~tacman_drake.state_codec.StateCodec` (``codec``; its object type has the fields
    ``X_WG_cmd`` (4×4), ``force_scale``, ``stage``, ``constraints``, ``termination`` and
    ``fault``, and ``cycles`` if ``HAS_CYCLES``), and the fault message (a string, abstract state).
    An update reads the object (:meth:`_load`), changes it and writes it back (:meth:`_store`);
    the object written is carried over to the next update as long as the vector is still the
    one it was written to (the same object the decode would give: no update pays for decoding
    what it wrote itself). The outputs read the vector alone, so they have no direct
    feedthrough; ``grasp_force`` also reads the time, and is recomputed whenever the time changes
    when ``GRASP_FORCE_TRACKS_TIME`` (its prerequisites: the state and the time). Otherwise (the
    paper's controller, kept as its records were made) it is cached with the state: during the
    grasp ramp its value is the ramp at the first read after each update, so a system that reads
    it earlier than the plant does changes the ramp's staircase (a known limit: tracking the time
    moves Tac-Man's smoke-suite playboard times by up to 0.8 s, docs/limits.md). The subclass declares
    its events and any further outputs (after these). The grasp: C_1 is recorded
    ``settle_time`` (s) after the ramp.
    """

    GRASP_FORCE_TRACKS_TIME = False
    """Whether ``grasp_force`` depends on the time and the state (recomputed when either changes)
    rather than on the state alone (cached until the state changes)."""
    HAS_CYCLES = False
    """Whether the state has a ``cycles`` field (execute–recover cycles); otherwise ``cycles`` is 0."""

    def __init__(self, initial_state, codec: StateCodec, *, grasp_force: float, ramp_time: float,
                 settle_time: float, n_markers: int):
        super().__init__()
        if not grasp_force > 0 or ramp_time < 0 or settle_time < 0:
            raise ValueError("grasp_force must be > 0 and ramp_time, settle_time >= 0")
        self._grasp = GraspForceRamp(grasp_force, ramp_time)
        self._settle_time = float(settle_time)
        self._n = int(n_markers)
        self._codec = codec
        self._ports = declare_tactile_inputs(self, self._n)
        self._state_index = self.DeclareDiscreteState(codec.pack(initial_state))
        self._carried = []  # [(bytes of the vector _store wrote last, that state object)]
        # Carried over only if the decode sets every attribute but the fault (which _load sets):
        # an attribute outside the layout would keep its value where a decode resets it.
        self._carry = set(vars(initial_state)) <= set(codec.names) | {"fault"}
        self._fault_index = self.DeclareAbstractState(AbstractValue.Make(""))
        deps = {self.discrete_state_ticket(self._state_index)}
        self._state_deps = deps
        self._cmd = codec.slice("X_WG_cmd")
        self._stage_slot = codec.slice("stage").start
        self._force_scale = codec.slice("force_scale").start
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       self._calc_command, prerequisites_of_calc=deps)
        # (the force is the state's scale on the ramp at the time: a function of both, and of no
        # input, so no direct feedthrough)
        force_deps = deps | {self.time_ticket()} if self.GRASP_FORCE_TRACKS_TIME else deps
        self.DeclareVectorOutputPort("grasp_force", 1, self._calc_force, prerequisites_of_calc=force_deps)
        self.declare_field_output("stage", "stage")
        self.declare_field_output("constraints", "constraints")
        if self.HAS_CYCLES:
            self.declare_field_output("cycles", "cycles")
        else:
            self.DeclareVectorOutputPort("cycles", 1, lambda c, o: o.SetFromVector([0.0]),
                                         prerequisites_of_calc=deps)
        self.declare_field_output("termination", "termination")
        self.DeclareStateOutputPort("state", self._state_index)

    @property
    def state_codec(self) -> StateCodec:
        """The layout of the ``state`` output (and of the discrete state)."""
        return self._codec

    def declare_field_output(self, name: str, field: str):
        """Declares a vector output ``name``: the state field ``field`` (a plain, not optional,
        field), computed from the state alone."""
        sl = self._codec.slice(field)
        return self.DeclareVectorOutputPort(
            name, sl.stop - sl.start,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._state_index).value()[sl]),
            prerequisites_of_calc=self._state_deps)

    def _vector(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state_index).value()

    def _load(self, context):
        """The state object of ``context``: the vector unpacked, and the fault message.

        When the vector is, bit for bit, the one the last :meth:`_store` wrote, the object stored
        then is handed back instead of a new decode of the same bytes: :meth:`_store` settled it
        (:meth:`~tacman_drake.state_codec.StateCodec.settle`) into what the decode would give.
        It is taken out as it is handed back, so an update that raises leaves nothing behind."""
        v = self._vector(context)
        try:
            vector, s = self._carried.pop()
        except IndexError:
            vector = None
        if vector is None or vector != v.tobytes():
            s = self._codec.unpack(v)
        s.fault = context.get_abstract_state(self._fault_index).get_value()
        return s

    def _store(self, state, s) -> None:
        """Writes the state object ``s`` into the update's ``state`` (and keeps ``s``, settled,
        for the next :meth:`_load`)."""
        out = state.get_mutable_discrete_state(self._state_index).get_mutable_value()
        self._codec.pack(s, out, settle=self._carry)
        fault = state.get_mutable_abstract_state(self._fault_index)
        if fault.get_value() != s.fault:
            fault.set_value(s.fault)
        if self._carry:
            self._carried[:] = [(out.tobytes(), s)]

    def _stage(self, context) -> int:
        return int(self._vector(context)[self._stage_slot])

    def _calc_command(self, context, output):
        output.set_value(RigidTransform(np.reshape(self._vector(context)[self._cmd], (4, 4))))

    def _calc_force(self, context, output):
        output.SetFromVector([self._vector(context)[self._force_scale] * self._grasp(context.get_time())])

    def fault_message(self, context) -> str:
        """Why the method faulted ("" if it did not)."""
        return context.get_abstract_state(self._fault_index).get_value()
