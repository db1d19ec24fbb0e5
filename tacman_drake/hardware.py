"""The hardware boundary over LCM: the same controller systems on a real robot or on the station.

Channels (messages in ``tacman_drake/lcmtypes/tacman_lcm.lcm``, package ``tacman_lcm``):

==================================== ===================== =========================================
channel                              message               who publishes
==================================== ===================== =========================================
``TACMAN_TACTILE_LEFT`` / ``_RIGHT`` ``tactile_frame``     the marker tracker of each pad (100 Hz)
``TACMAN_GRIPPER_STATE``             ``gripper_state``     the arm driver: X_WG measured (100 Hz)
``TACMAN_GRIPPER_COMMAND``           ``gripper_command``   the method: X_WG_command, grasp force
==================================== ===================== =========================================

A ``tactile_frame`` carries p_SM of every marker (m, sensor frame S), a validity mask (a marker
the tracker lost has ``valid = 0``; the decoder reports it NaN, which the methods leave out),
X_GS (the finger opening) and the frame's stamp (:mod:`tacman_drake.frames`): ``capture_utime``,
its exposure time (µs on the robot clock), and ``sequence``, the camera's frame counter; ``utime``
is when the message was published. The decoder's ``frame_stamp`` port gives them back as
[t_capture (s), sequence] — exact to 1 µs — for the methods' ``frame_stamp_left`` /
``frame_stamp_right`` inputs, which take a frame as new only when its sequence number is higher
than any seen (a frame the station publishes again, or a tracker repeats, is no new frame).
Before any message has arrived it reads :data:`NO_FRAME_STAMP`, [0, −1]: no frame yet (every
camera sequence number is ≥ 0).

:func:`MakeLcmStation` is the simulated robot: the station publishing its sensors and obeying the
command channel; :func:`MakeLcmController` is a method alone on the channels. Between processes
use LCM's ``tcpq://127.0.0.1:PORT`` with the loopback hub of :mod:`tacman_drake.lcm_hub`
(``tacman-drake lcm-hub``); in one process ``memq://``. Never LCM's default multicast URL:
:func:`check_url` refuses anything that is not loopback.

Encoders and decoders are LeafSystems with the ``.. pydrake_system::`` blocks below; they are
pure conversions, tested on their own.
"""

import math
from urllib.parse import urlparse

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from tacman_drake.frames import STAMP_SIZE
from tacman_drake.lcmtypes.tacman_lcm import gripper_command, gripper_state, tactile_frame

CHANNEL_TACTILE = {"left": "TACMAN_TACTILE_LEFT", "right": "TACMAN_TACTILE_RIGHT"}
CHANNEL_STATE = "TACMAN_GRIPPER_STATE"
CHANNEL_COMMAND = "TACMAN_GRIPPER_COMMAND"
PUBLISH_PERIOD = 0.01  # s: sensors, state and commands at 100 Hz
NO_FRAME_STAMP = (0.0, -1.0)
"""The decoder's ``frame_stamp`` [t_capture, sequence] before any frame (an empty or mis-sized
message): finite, so the methods' frame clock accepts it, and a sequence number below every
camera's (≥ 0), so it is never a new frame."""


def check_url(url: str) -> str:
    """``url`` if it is an LCM URL on the loopback (``memq://``, ``tcpq://127.0.0.1:PORT``,
    ``udpm://127.x.x.x:PORT``); ValueError otherwise (these machines allow 127.0.0.0/8 only, and
    LCM's default ``udpm://239.255.76.67`` is multicast)."""
    parsed = urlparse(url)
    if parsed.scheme == "memq":
        return url
    if parsed.scheme in ("tcpq", "udpm") and parsed.hostname is not None and \
            (parsed.hostname.startswith("127.") or parsed.hostname == "localhost") and parsed.port:
        return url
    raise ValueError(f"LCM URL {url!r}: use memq:// or tcpq://127.0.0.1:PORT (loopback only; never the "
                     "default multicast udpm://239.255.76.67)")


def _pose_to_lcm(X: RigidTransform):
    q = X.rotation().ToQuaternion()
    return [float(x) for x in X.translation()], [q.w(), q.x(), q.y(), q.z()]


def _pose_from_lcm(p, q) -> RigidTransform:
    quat = np.asarray(q, dtype=float)
    n = np.linalg.norm(quat)
    if not (np.all(np.isfinite(quat)) and n > 0 and np.all(np.isfinite(p))):
        return RigidTransform(RotationMatrix(np.full((3, 3), np.nan)), np.full(3, np.nan))
    quat = quat / n
    return RigidTransform(Quaternion(quat), np.asarray(p, dtype=float))


def encode_tactile(t: float, p_SM: np.ndarray, X_GS: RigidTransform, stamp) -> tactile_frame:
    """A ``tactile_frame`` published at time t (s) from p_SM (n, 3) (NaN rows: lost markers), X_GS
    and the frame's ``stamp`` [t_capture (s), sequence] (``capture_utime`` = t_capture rounded to
    the µs). A non-finite stamp or a fractional sequence number is a ValueError."""
    t_capture, seq = (float(x) for x in np.asarray(stamp, dtype=float).reshape(2))
    if not (math.isfinite(t_capture) and math.isfinite(seq) and seq == round(seq)):
        raise ValueError(f"frame stamp must be [t_capture, whole sequence number], got {list(stamp)}")
    p = np.asarray(p_SM, dtype=float).reshape(-1, 3)
    valid = np.all(np.isfinite(p), axis=1)
    msg = tactile_frame()
    msg.utime = int(round(1e6 * t))
    msg.capture_utime = int(round(1e6 * t_capture))
    msg.sequence = int(round(seq))
    msg.num_markers = len(p)
    msg.valid = [int(v) for v in valid]
    msg.p_SM = np.where(valid[:, None], p, 0.0).tolist()
    msg.p_GS, msg.quaternion_GS = _pose_to_lcm(X_GS)
    return msg


def decode_tactile(msg: tactile_frame, n_markers: int):
    """(p_SM (n, 3) with lost markers NaN, X_GS, stamp [t_capture (s), sequence]) of a
    ``tactile_frame``; an empty or mis-sized frame (no message yet, another sensor) reads all NaN,
    which the methods fault on, with the stamp :data:`NO_FRAME_STAMP` (no frame)."""
    if msg.num_markers != n_markers or len(msg.p_SM) != n_markers:
        return (np.full((n_markers, 3), np.nan), _pose_from_lcm([np.nan] * 3, [np.nan] * 4),
                np.array(NO_FRAME_STAMP))
    p = np.asarray(msg.p_SM, dtype=float).reshape(n_markers, 3)
    p[np.asarray(msg.valid) == 0] = np.nan
    stamp = np.array([1e-6 * msg.capture_utime, float(msg.sequence)])
    return p, _pose_from_lcm(msg.p_GS, msg.quaternion_GS), stamp


class TactileFrameEncoder(LeafSystem):
    """Markers, X_GS and the frame's stamp → a ``tactile_frame`` message (``utime``: the
    context's time, i.e. when it is published).

    .. pydrake_system::

        name: TactileFrameEncoder
        input_ports:
        - markers
        - X_GS
        - frame_stamp
        output_ports:
        - message

    - ``frame_stamp``: [t_capture (s), sequence number] of the frame on ``markers`` (the sensor's
      ``frame_stamp``), written as ``capture_utime`` (µs) and ``sequence``.
    """

    def __init__(self, n_markers: int):
        super().__init__()
        self._n = int(n_markers)
        self.DeclareVectorInputPort("markers", 3 * self._n)
        self.DeclareAbstractInputPort("X_GS", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorInputPort("frame_stamp", STAMP_SIZE)
        self.DeclareAbstractOutputPort("message", lambda: AbstractValue.Make(tactile_frame()), self._calc)

    def _calc(self, context, output):
        p = self.get_input_port(0).Eval(context).reshape(self._n, 3)
        output.set_value(encode_tactile(context.get_time(), p, self.get_input_port(1).Eval(context),
                                        self.get_input_port(2).Eval(context)))


class TactileFrameDecoder(LeafSystem):
    """A ``tactile_frame`` message → markers (lost ones NaN), X_GS and the frame's stamp.

    .. pydrake_system::

        name: TactileFrameDecoder
        input_ports:
        - message
        output_ports:
        - markers
        - X_GS
        - frame_stamp

    - ``frame_stamp``: [capture_utime·1e-6 (s), sequence] — for the methods'
      ``frame_stamp_left`` / ``frame_stamp_right``; :data:`NO_FRAME_STAMP` [0, −1] before the
      first message (or for a mis-sized one): no frame yet.
    """

    def __init__(self, n_markers: int):
        super().__init__()
        self._n = int(n_markers)
        self.DeclareAbstractInputPort("message", AbstractValue.Make(tactile_frame()))
        self.DeclareVectorOutputPort("markers", 3 * self._n,
                                     lambda c, o: o.SetFromVector(self._decode(c)[0].ravel()))
        self.DeclareAbstractOutputPort("X_GS", lambda: AbstractValue.Make(RigidTransform()),
                                       lambda c, o: o.set_value(self._decode(c)[1]))
        self.DeclareVectorOutputPort("frame_stamp", STAMP_SIZE,
                                     lambda c, o: o.SetFromVector(self._decode(c)[2]))

    def _decode(self, context):
        return decode_tactile(self.get_input_port(0).Eval(context), self._n)


class GripperStateEncoder(LeafSystem):
    """X_WG_measured → a ``gripper_state`` message.

    .. pydrake_system::

        name: GripperStateEncoder
        input_ports:
        - X_WG
        output_ports:
        - message
    """

    def __init__(self):
        super().__init__()
        self.DeclareAbstractInputPort("X_WG", AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort("message", lambda: AbstractValue.Make(gripper_state()), self._calc)

    def _calc(self, context, output):
        msg = gripper_state()
        msg.utime = int(round(1e6 * context.get_time()))
        msg.p_WG, msg.quaternion_WG = _pose_to_lcm(self.get_input_port(0).Eval(context))
        output.set_value(msg)


class GripperStateDecoder(LeafSystem):
    """A ``gripper_state`` message → X_WG_measured (NaN before the first message: the methods
    then hold and fault).

    .. pydrake_system::

        name: GripperStateDecoder
        input_ports:
        - message
        output_ports:
        - X_WG
    """

    def __init__(self):
        super().__init__()
        self.DeclareAbstractInputPort("message", AbstractValue.Make(gripper_state()))
        self.DeclareAbstractOutputPort("X_WG", lambda: AbstractValue.Make(RigidTransform()), self._calc)

    def _calc(self, context, output):
        msg = self.get_input_port(0).Eval(context)
        if msg.utime == 0 and not any(msg.quaternion_WG):
            output.set_value(_pose_from_lcm([np.nan] * 3, [np.nan] * 4))
        else:
            output.set_value(_pose_from_lcm(msg.p_WG, msg.quaternion_WG))


class GripperCommandEncoder(LeafSystem):
    """X_WG_command and grasp_force → a ``gripper_command`` message.

    .. pydrake_system::

        name: GripperCommandEncoder
        input_ports:
        - X_WG_command
        - grasp_force
        output_ports:
        - message
    """

    def __init__(self):
        super().__init__()
        self.DeclareAbstractInputPort("X_WG_command", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorInputPort("grasp_force", 1)
        self.DeclareAbstractOutputPort("message", lambda: AbstractValue.Make(gripper_command()), self._calc)

    def _calc(self, context, output):
        msg = gripper_command()
        msg.utime = int(round(1e6 * context.get_time()))
        msg.p_WG, msg.quaternion_WG = _pose_to_lcm(self.get_input_port(0).Eval(context))
        msg.grasp_force = float(self.get_input_port(1).Eval(context)[0])
        output.set_value(msg)


class GripperCommandDecoder(LeafSystem):
    """A ``gripper_command`` message → X_WG_command and grasp_force. Before the first command, or
    for a non-finite one, it holds ``X_WG_hold`` with no squeeze: the robot never moves on
    garbage.

    .. pydrake_system::

        name: GripperCommandDecoder
        input_ports:
        - message
        output_ports:
        - X_WG_command
        - grasp_force
    """

    def __init__(self, X_WG_hold: RigidTransform):
        super().__init__()
        self._hold = RigidTransform(X_WG_hold)
        self.DeclareAbstractInputPort("message", AbstractValue.Make(gripper_command()))
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       lambda c, o: o.set_value(self._decode(c)[0]))
        self.DeclareVectorOutputPort("grasp_force", 1, lambda c, o: o.SetFromVector([self._decode(c)[1]]))

    def _decode(self, context):
        msg = self.get_input_port(0).Eval(context)
        X = _pose_from_lcm(msg.p_WG, msg.quaternion_WG)
        if msg.utime == 0 and not any(msg.quaternion_WG) or not np.all(np.isfinite(X.GetAsMatrix4())) \
                or not math.isfinite(msg.grasp_force):
            return self._hold, 0.0
        return X, float(msg.grasp_force)


def MakeLcmStation(scenario, lcm):
    """The simulated robot on LCM: the station (named ``station``) publishing both pads'
    ``tactile_frame`` (with the sensors' ``frame_stamp_*``: a frame published again keeps its
    stamp) and the ``gripper_state`` at 100 Hz, and obeying ``gripper_command``
    (holding the start pose, no squeeze, until the first one). Returns (diagram, station, info)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem

    from tacman_drake.station import MakeTacManStation, station_info

    station = MakeTacManStation(scenario)

    info = station_info(station)
    n = scenario.gel.marker_rows * scenario.gel.marker_cols
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    builder.AddNamedSystem("station", station)
    for side in ("left", "right"):
        enc = builder.AddNamedSystem(f"tactile_{side}_encoder", TactileFrameEncoder(n))
        builder.Connect(station.GetOutputPort(f"markers_{side}"), enc.GetInputPort("markers"))
        builder.Connect(station.GetOutputPort(f"X_GS_{side}"), enc.GetInputPort("X_GS"))
        builder.Connect(station.GetOutputPort(f"frame_stamp_{side}"), enc.GetInputPort("frame_stamp"))
        pub = builder.AddNamedSystem(f"tactile_{side}_publisher", LcmPublisherSystem.Make(
            CHANNEL_TACTILE[side], tactile_frame, lcm, publish_period=PUBLISH_PERIOD))
        builder.Connect(enc.get_output_port(), pub.get_input_port())
    enc = builder.AddNamedSystem("gripper_state_encoder", GripperStateEncoder())
    builder.Connect(station.GetOutputPort("X_WG_measured"), enc.get_input_port())
    pub = builder.AddNamedSystem("gripper_state_publisher", LcmPublisherSystem.Make(
        CHANNEL_STATE, gripper_state, lcm, publish_period=PUBLISH_PERIOD))
    builder.Connect(enc.get_output_port(), pub.get_input_port())
    sub = builder.AddNamedSystem("gripper_command_subscriber", LcmSubscriberSystem.Make(
        CHANNEL_COMMAND, gripper_command, lcm))
    dec = builder.AddNamedSystem("gripper_command_decoder", GripperCommandDecoder(info.X_WG0))
    builder.Connect(sub.get_output_port(), dec.get_input_port())
    builder.Connect(dec.GetOutputPort("X_WG_command"), station.GetInputPort("X_WG_command"))
    builder.Connect(dec.GetOutputPort("grasp_force"), station.GetInputPort("grasp_force"))
    diagram = builder.Build()
    diagram.set_name("lcm_station")
    return diagram, station, info


def MakeLcmController(controller, n_markers: int, lcm, *, wait_timeout: float = 0.0, preprocessor=None):
    """A tactile method (``TacManController`` or ``TacManServo``) alone on LCM: its inputs from
    the tactile and gripper-state channels (markers, X_GS and ``frame_stamp_*`` from each pad's
    ``tactile_frame``), its command published at 100 Hz. ``preprocessor`` (a
    :class:`~tacman_drake.preprocess.TactilePreprocessor`, e.g.
    :func:`~tacman_drake.preprocess.make_preprocessor` of the scenario): the pre-processing step,
    on the robot's side, between the decoded markers and stamps and the method. ``wait_timeout``
    (s): at initialization, wait this long for each channel's first message (0, Drake's default:
    not at all — a method initialized before the robot's first state and frames faults at once,
    with no pose to hold). Returns the diagram."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem

    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    builder.AddNamedSystem("controller", controller)
    if preprocessor is not None:
        builder.AddNamedSystem("tactile_preprocessor", preprocessor)
    for side in ("left", "right"):
        sub = builder.AddNamedSystem(f"tactile_{side}_subscriber", LcmSubscriberSystem.Make(
            CHANNEL_TACTILE[side], tactile_frame, lcm,
            wait_for_message_on_initialization_timeout=wait_timeout))
        dec = builder.AddNamedSystem(f"tactile_{side}_decoder", TactileFrameDecoder(n_markers))
        builder.Connect(sub.get_output_port(), dec.get_input_port())
        builder.Connect(dec.GetOutputPort("X_GS"), controller.GetInputPort(f"X_GS_{side}"))
        for kind in ("markers", "frame_stamp"):
            source = dec.GetOutputPort(kind)
            if preprocessor is not None:
                builder.Connect(source, preprocessor.GetInputPort(f"{kind}_{side}"))
                source = preprocessor.GetOutputPort(f"{kind}_{side}")
            builder.Connect(source, controller.GetInputPort(f"{kind}_{side}"))
    sub = builder.AddNamedSystem("gripper_state_subscriber", LcmSubscriberSystem.Make(
        CHANNEL_STATE, gripper_state, lcm, wait_for_message_on_initialization_timeout=wait_timeout))
    dec = builder.AddNamedSystem("gripper_state_decoder", GripperStateDecoder())
    builder.Connect(sub.get_output_port(), dec.get_input_port())
    builder.Connect(dec.get_output_port(), controller.GetInputPort("X_WG_measured"))
    enc = builder.AddNamedSystem("gripper_command_encoder", GripperCommandEncoder())
    builder.Connect(controller.GetOutputPort("X_WG_command"), enc.GetInputPort("X_WG_command"))
    builder.Connect(controller.GetOutputPort("grasp_force"), enc.GetInputPort("grasp_force"))
    pub = builder.AddNamedSystem("gripper_command_publisher", LcmPublisherSystem.Make(
        CHANNEL_COMMAND, gripper_command, lcm, publish_period=PUBLISH_PERIOD))
    builder.Connect(enc.get_output_port(), pub.get_input_port())
    diagram = builder.Build()
    diagram.set_name("lcm_controller")
    return diagram


def _wait_for(lcm, channels, timeout: float, who: str, *, while_waiting=None):
    """Pumps ``lcm`` until every channel in ``channels`` has delivered a message."""
    import time

    seen = {ch: 0 for ch in channels}
    for ch in channels:
        lcm.Subscribe(ch, lambda data, ch=ch: seen.__setitem__(ch, seen[ch] + 1))
    deadline = time.monotonic() + timeout
    last_call = 0.0
    while not all(seen.values()):
        if time.monotonic() > deadline:
            missing = [ch for ch, k in seen.items() if not k]
            raise TimeoutError(f"{who}: no message on {', '.join(missing)} within {timeout:g} s")
        lcm.HandleSubscriptions(20)
        if while_waiting is not None and time.monotonic() - last_call > 0.1:
            last_call = time.monotonic()
            while_waiting()


def run_lcm_station(scenario, url: str, *, simulation_time: float, stop_on_success: bool = False,
                    wait: float = 60.0, realtime_rate: float = 1.0, lockstep: bool = False,
                    progress=None) -> dict:
    """Runs the simulated robot on LCM (``tacman-drake station --lcm URL``): publishes its first
    frames until a command arrives, then simulates at ``realtime_rate`` for ``simulation_time`` s
    obeying the command channel. ``lockstep``: before each 10 ms step, wait until the method's
    latest command is at most two periods old in the station's time (each side publishes a
    boundary time's message in its next step) (a co-simulation as
    deterministic as one process, whatever either side's speed; a real robot does not wait).
    Returns the ground-truth record (the evaluator's; nothing of it is published): success,
    progress, target, time_to_success_s, sim/wall time."""
    import time

    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from tacman_drake.objects import ObjectKinematics
    from tacman_drake.perturb import resolve_scenario

    scenario, _ = resolve_scenario(scenario)
    lcm = DrakeLcm(check_url(url))
    diagram, station, info = MakeLcmStation(scenario, lcm)
    context = diagram.CreateDefaultContext()
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    kinematics = ObjectKinematics(scenario.object)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    command_time = [-1.0]
    lcm.Subscribe(CHANNEL_COMMAND, lambda data: command_time.__setitem__(
        0, max(command_time[0], 1e-6 * gripper_command.decode(data).utime)))
    _wait_for(lcm, [CHANNEL_COMMAND], wait, "station", while_waiting=lambda: diagram.ForcedPublish(context))
    simulator.set_target_realtime_rate(realtime_rate)
    wall0 = time.perf_counter()
    t, q, t_above = 0.0, 0.0, None
    step = PUBLISH_PERIOD if lockstep else 0.05
    while t < simulation_time - 1e-9:
        if lockstep:
            deadline = time.monotonic() + wait
            while command_time[0] < t - 2 * PUBLISH_PERIOD - 1e-9:  # each side handles a boundary
                # time's publish in its next step: the loop closes two periods late
                if time.monotonic() > deadline:
                    raise TimeoutError(f"station: no command for t = {t:.2f} s within {wait:g} s (latest "
                                       f"command: t = {command_time[0]:.3f} s)")
                lcm.HandleSubscriptions(5)
        t = min(t + step, simulation_time)
        simulator.AdvanceTo(t)
        q = kinematics.progress(plant.GetPositions(plant_context, info.object_instance))
        t_above = (t if t_above is None else t_above) if q >= kinematics.target else None
        if progress is not None:
            progress(t, simulation_time, q)
        if stop_on_success and t_above is not None:
            break
    success = bool(q >= kinematics.target)
    return {"scenario": scenario.name, "role": "station", "url": url, "success": success,
            "progress": round(float(q), 5), "target": round(float(kinematics.target), 5),
            "sr_w": round(float(min(max(q, 0.0), kinematics.target) / kinematics.target), 4),
            "time_to_success_s": round(t_above, 3) if success else None, "sim_time_s": round(t, 4),
            "wall_time_s": round(time.perf_counter() - wall0, 3)}


def run_lcm_control(scenario, method: str, url: str, *, duration: float, wait: float = 60.0) -> dict:
    """Runs a tactile method alone on LCM (``tacman-drake control --lcm URL``): waits for the
    first tactile frames and gripper state, then runs on the robot's clock — its time is the
    latest ``gripper_state.utime`` (on hardware the driver's clock, in simulation the station's
    simulated time, so a station slower than real time is followed, not outrun) — until it is
    done or faults, or for ``duration`` s. Returns its stage, termination and fault, and per pad
    (``frames``) what its ``frame_stamp`` input showed after each step: ``new`` (steps with a
    sequence number above every one before), ``first`` / ``last`` (the first valid and the highest
    sequence number; -1: no frame) and ``behind`` (steps showing a lower number than one seen
    before: an out-of-order frame)."""
    import time

    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from tacman_drake.schema import Stage, Termination
    from tacman_drake.methods import get_method, method_names
    from tacman_drake.perturb import resolve_scenario

    if not get_method(method).tactile:
        tactile = ", ".join(method_names(tactile=True))
        raise ValueError(f"control --lcm runs a tactile method ({tactile}), got {method!r}")
    scenario, _ = resolve_scenario(scenario)
    lcm = DrakeLcm(check_url(url))
    controller = get_method(method).build(scenario, RigidTransform())  # X_WG0 is read from its ports
    n = scenario.gel.marker_rows * scenario.gel.marker_cols
    preprocessor = None
    if scenario.preprocess.enabled:  # the pre-processing step runs on the robot's side
        from tacman_drake.preprocess import make_preprocessor

        preprocessor = make_preprocessor(scenario)
    diagram = MakeLcmController(controller, n, lcm, preprocessor=preprocessor)
    robot_time = [0.0]
    lcm.Subscribe(CHANNEL_STATE, lambda data: robot_time.__setitem__(
        0, max(robot_time[0], 1e-6 * gripper_state.decode(data).utime)))
    _wait_for(lcm, [CHANNEL_TACTILE["left"], CHANNEL_TACTILE["right"], CHANNEL_STATE], wait, "control")
    context = diagram.CreateDefaultContext()
    controller_context = controller.GetMyContextFromRoot(context)
    simulator = Simulator(diagram, context)
    # Initialization events update simultaneously: the first pass copies the received messages
    # into the subscribers' state, the second lets the method read C_0 from them.
    simulator.Initialize()
    simulator.Initialize()
    diagram.ForcedPublish(context)  # the first command: the station starts on it
    wall0 = time.perf_counter()
    last_message = time.monotonic()
    t = 0.0
    stage = Stage.GRASP
    ended = "duration"
    frames = {side: {"new": 0, "first": -1, "last": -1, "behind": 0} for side in ("left", "right")}

    def watch_frames():
        for side, f in frames.items():
            seq = int(controller.GetInputPort(f"frame_stamp_{side}").Eval(controller_context)[1])
            if seq > f["last"]:
                f["new"] += 1
                f["first"] = seq if f["first"] < 0 else f["first"]
                f["last"] = seq
            elif seq < f["last"]:
                f["behind"] += 1

    watch_frames()
    while t < duration - 1e-9:
        before = robot_time[0]
        lcm.HandleSubscriptions(10)
        if robot_time[0] > before:
            last_message = time.monotonic()
        elif time.monotonic() - last_message > wait:  # the robot is gone (or the episode ended)
            ended = f"no gripper state for {wait:g} s"
            break
        target = min(robot_time[0], duration)
        if target > t:
            simulator.AdvanceTo(target)
            t = target
            watch_frames()
        stage = Stage(int(controller.GetOutputPort("stage").Eval(controller_context)[0]))
        if stage in (Stage.DONE, Stage.FAULT):
            ended = "method"
            break
    code = int(controller.GetOutputPort("termination").Eval(controller_context)[0])
    return {"role": "control", "method": method, "url": url, "ended": ended, "stage": stage.name.lower(),
            "termination": Termination(code).name.lower() if code else "running",
            "fault": controller.fault_message(controller_context), "frames": frames,
            "sim_time_s": round(t, 4),
            "wall_time_s": round(time.perf_counter() - wall0, 3)}
