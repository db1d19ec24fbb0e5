"""The tactile methods' state in the context: the codec on its own (every field kind round-trips
exactly, bad shapes are named), and a method's state logged with Drake's own logger."""

from dataclasses import dataclass, field

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from tacman_drake.catalog import load_scenario
from tacman_drake.controller import TacManController, state_codec
from tacman_drake.frames import PoseHistory
from tacman_drake.methods import get_method
from tacman_drake.params import TacManParams
from tacman_drake.schema import Stage
from tacman_drake.state_codec import Array, ArrayList, Recent, Scalar, StateCodec, tuple_record
from tacman_drake.station import MakeTacManStation
from tacman_drake.tactile import TACTILE_INPUTS, TactileFrames


@dataclass
class _S:
    i: int = 0
    x: float = float("nan")
    flag: bool = False
    A: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    maybe: np.ndarray = None
    mask: np.ndarray = None
    pads: list = None
    recent: list = field(default_factory=list)
    pair: tuple = (0.0, np.zeros(3))
    poses: PoseHistory = None


CODEC = StateCodec(_S, [
    ("i", Scalar("int")), ("x", Scalar()), ("flag", Scalar("bool")), ("A", Array((2, 3))),
    ("maybe", Array((4, 4), optional=True)), ("mask", Array((5,), bool, optional=True)),
    ("pads", ArrayList(2, (3, 3), optional=True)), ("recent", Recent(3, (3,))),
    ("pair", tuple_record(("a", "b"), [Scalar(), Array((3,))])), ("poses", PoseHistory.state_field(4)),
])


def test_every_field_kind_round_trips_exactly():
    rng = np.random.default_rng(1)
    poses = PoseHistory(4)
    poses.push(0.1, np.eye(4))
    s = _S(i=-7, x=-np.inf, flag=True, A=rng.normal(size=(2, 3)), maybe=rng.normal(size=(4, 4)),
           mask=np.array([True, False, True, True, False]),
           pads=[rng.normal(size=(3, 3)), np.full((3, 3), np.nan)],
           recent=[np.full(3, float(k)) for k in range(5)], pair=(0.25, rng.normal(size=3)), poses=poses)
    v = CODEC.pack(s)
    assert v.shape == (CODEC.size,)
    back = CODEC.unpack(v)
    assert back.i == -7 and isinstance(back.i, int) and back.x == -np.inf and back.flag is True
    assert np.array_equal(back.A, s.A) and np.array_equal(back.maybe, s.maybe)
    assert back.mask.dtype == bool and np.array_equal(back.mask, s.mask)
    assert np.array_equal(back.pads[0], s.pads[0]) and np.all(np.isnan(back.pads[1]))
    assert [r[0] for r in back.recent] == [2.0, 3.0, 4.0]  # the newest three of five
    assert back.pair[0] == 0.25 and np.array_equal(back.pair[1], s.pair[1])
    assert back.poses.n == 1 and np.array_equal(back.poses.X[0], np.eye(4))
    back.A[0, 0] = 99.0  # a copy: the vector is not changed
    assert CODEC.unpack(v).A[0, 0] == s.A[0, 0]


def test_none_fields_round_trip_and_slices_name_the_fields():
    back = CODEC.unpack(CODEC.pack(_S()))
    assert back.maybe is None and back.mask is None and back.pads is None and back.poses is None
    assert back.recent == []
    assert CODEC.slice("A") == slice(3, 9)
    with pytest.raises(KeyError, match="no state field 'nope'"):
        CODEC.slice("nope")


def test_bad_shapes_and_lengths_are_named():
    with pytest.raises(ValueError, match=r"shape \(2, 3\) given shape \(3,\)"):
        CODEC.pack(_S(A=np.zeros(3)))
    with pytest.raises(ValueError, match="holds 2 arrays, given 1"):
        CODEC.pack(_S(pads=[np.zeros((3, 3))]))
    with pytest.raises(ValueError, match=f"has {CODEC.size} entries"):
        CODEC.unpack(np.zeros(3))
    with pytest.raises(ValueError, match="declared twice"):
        StateCodec(_S, [("i", Scalar()), ("i", Scalar())])


def test_the_controllers_state_round_trips_with_frames():
    codec = state_codec(49, TacManParams())
    from tacman_drake.controller import _State

    s = _State(frames=TactileFrames(), cycle_positions=[np.zeros(3)], p_SM0=[np.zeros((49, 3))] * 2)
    s.frames.clocks[0].observe([0.01, 1.0], 0.02)
    back = codec.unpack(codec.pack(s))
    assert back.frames.clocks[0].seq == 1.0 and back.frames.clocks[0].n_new == 1
    assert back.frames.p_SM == [None, None] and back.stage == int(Stage.GRASP)


def test_a_controllers_state_logs_with_a_drake_logger():
    """The controller's whole state is its ``state`` output (the discrete state): logged with
    ``LogVectorOutput`` over the grasp and the first steps of the pull, the stage field goes
    GRASP → EXECUTE when the grasp settles (0.6 s) and the commanded travel grows."""
    scenario = load_scenario("drawer")
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeTacManStation(scenario))
    controller = builder.AddNamedSystem("tacman", get_method("tacman").build(scenario, None))
    assert isinstance(controller, TacManController)
    for name in ("X_WG_command", "grasp_force"):
        builder.Connect(controller.GetOutputPort(name), station.GetInputPort(name))
    for name in TACTILE_INPUTS:
        builder.Connect(station.GetOutputPort(name), controller.GetInputPort(name))
    logger = LogVectorOutput(controller.GetOutputPort("state"), builder, publish_period=0.05)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(1.0)
    log = logger.FindLog(simulator.get_context())
    codec = controller.state_codec
    t = log.sample_times()
    stage = log.data()[codec.slice("stage").start]
    travel = log.data()[codec.slice("travel").start]
    assert log.data().shape[0] == codec.size
    assert set(stage[t < 0.55]) == {float(Stage.GRASP)}
    assert set(stage[t > 0.65]) == {float(Stage.EXECUTE)}
    assert travel[-1] > 0.0 and np.all(np.diff(travel) >= 0)
    assert np.array_equal(codec.unpack(log.data()[:, -1]).X_WG_cmd,
                          controller.GetOutputPort("X_WG_command").Eval(
                              controller.GetMyContextFromRoot(simulator.get_context())).GetAsMatrix4())
