"""The methods an episode can run, one registry entry each.

A :class:`Method` says what the method builds (its system, from the scenario and the settled grasp
pose X_WG0), which station it needs (a scenario transform, e.g. a torque-controlled arm), whether it
is a tactile method (the robot-side tactile inputs of :class:`tacman_drake.tactile.TactileMethod`
and its stage / constraints / cycles / termination outputs) and how it finishes (a time after
which the episode ends, or the episode's own time limit). Everything that tells methods apart asks
this registry; nothing else compares method names.

Adding a method is one :func:`register_method` call and one system::

    from tacman_drake.methods import Method, register_method

    register_method(Method("hold", build=lambda scenario, X_WG0: HoldController(X_WG0),
                           summary="holds the grasp"))
    run_episode(load_scenario("drawer"), "hold")

The system needs the input/output ports of its kind: every method outputs ``X_WG_command``
(RigidTransform) and ``grasp_force`` (N, size 1); a tactile method is wired to the tactile inputs
and must have the common outputs (derive it from ``TactileMethod``).

This module imports no pydrake (the command line's ``--help`` reads the names from it): the
built-in methods' builders import their systems when called.
"""

from dataclasses import dataclass
from typing import Callable, Optional


@dataclass(frozen=True)
class Method:
    """One method of the registry.

    - ``name``: what ``run --method`` and ``eval --methods`` call it.
    - ``build(scenario, X_WG0)``: the method's system; ``scenario`` is the resolved scenario the
      station was built from (``station`` applied), X_WG0 the gripper's pose at the start.
    - ``tactile``: wired to the tactile ports; the evaluator reads its stage, cycles, termination
      and fault, and ends the episode when it reports DONE or FAULT.
    - ``station(scenario)``: the scenario the station is built from (default: unchanged).
    - ``finish_time(system)``: s, when the method is through (the episode ends 0.5 s later), or
      None (default): it runs until the episode's time limit or its own DONE.
    - ``summary``: one phrase for ``--help``; ``label``: its name in tables and figures.
    """

    name: str
    build: Callable
    tactile: bool = False
    station: Optional[Callable] = None
    finish_time: Optional[Callable] = None
    summary: str = ""
    label: str = ""

    def station_scenario(self, scenario):
        """The scenario the station is built from for this method."""
        return scenario if self.station is None else self.station(scenario)


_REGISTRY: dict = {}


def register_method(method: Method, *, replace: bool = False) -> Method:
    """Adds ``method`` to the registry (``replace``: over an entry of the same name; otherwise
    a name already taken is a ValueError)."""
    if not isinstance(method, Method):
        raise TypeError(f"register_method takes a Method, got {type(method).__name__}")
    if not method.name or not method.name.replace("_", "").isalnum():
        raise ValueError(f"method name must be a non-empty identifier, got {method.name!r}")
    if method.name in _REGISTRY and not replace:
        raise ValueError(f"method {method.name!r} is already registered (replace=True to override)")
    _REGISTRY[method.name] = method
    return method


def unregister_method(name: str) -> None:
    """Removes a registered method (a test's own, say); a built-in cannot be removed."""
    if name in BUILTIN_METHODS:
        raise ValueError(f"{name!r} is a built-in method")
    _REGISTRY.pop(name, None)


def get_method(name: str) -> Method:
    """The registered method called ``name``; ValueError naming the choices otherwise."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown method {name!r}; choose from {', '.join(_REGISTRY)}") from None


def method_names(*, tactile: Optional[bool] = None) -> tuple:
    """The registered methods' names in registration order (``tactile``: only those that are, or
    are not, tactile)."""
    return tuple(n for n, m in _REGISTRY.items() if tactile is None or m.tactile == tactile)


def parse_cases(text: str) -> list:
    """``NAME:METHOD,...`` (a study's ``--cases``) → [(scenario name, method name)]; ValueError
    names the malformed entry (no colon, an empty name, a method not registered)."""
    cases = []
    for item in (part.strip() for part in text.split(",")):
        name, sep, method = item.partition(":")
        if not sep or not name or method not in method_names():
            raise ValueError(f"--cases entry {item!r}: expected NAME:METHOD with METHOD one of "
                             f"{', '.join(method_names())}")
        cases.append((name, method))
    if not cases:
        raise ValueError("--cases is empty")
    return cases


# -- the built-in methods ----------------------------------------------------------------------

def _build_tacman(scenario, X_WG0):
    from tacman_drake.controller import TacManController

    return TacManController.from_scenario(scenario)


def _build_servo(scenario, X_WG0):
    from tacman_drake.servo import TacManServo

    return TacManServo.from_scenario(scenario)


def _servo_station(scenario):
    from tacman_drake.servo import servo_scenario

    return servo_scenario(scenario)


def _build_preplanned(scenario, X_WG0):
    from tacman_drake.baselines import make_preplanned

    return make_preplanned(scenario, X_WG0)


IMPEDANCE_PULL_DISTANCE = 1.2
"""m: how far the impedance baseline's equilibrium travels along its preliminary direction. The
same for every object (a prior-free method cannot know the stroke): longer than any suite
object's handle path (the longest playboard groove is 0.93 m, a 60° door arc ≤ 0.5 m), so a
straight pull is never cut short of what an object needs; the episode ends 0.5 s after it."""


def _build_impedance(scenario, X_WG0):
    from tacman_drake.impedance import make_impedance_pull

    return make_impedance_pull(scenario, X_WG0, distance=IMPEDANCE_PULL_DISTANCE)


def _impedance_station(scenario):
    from tacman_drake.impedance import impedance_scenario

    return impedance_scenario(scenario)


def _own_finish_time(system) -> float:
    return system.finish_time()


DEFAULT_METHOD = "tacman"
"""The method ``run``, ``bench`` and ``sweep`` use when none is named."""

BUILTIN_METHODS = ("tacman", "servo", "preplanned", "impedance")
"""The methods the package ships: the paper's tactile controller, the continuous tactile servo,
and the two baselines (a pre-planned trajectory from a kinematic prior, a Cartesian impedance
pull)."""

for _m in (
    Method("tacman", _build_tacman, tactile=True,
           summary="the paper's tactile controller", label="Tac-Man"),
    Method("servo", _build_servo, tactile=True, station=_servo_station,
           summary="the continuous tactile servo (same ports, no execute/recover alternation)",
           label="Tac-Man servo"),
    Method("preplanned", _build_preplanned, finish_time=_own_finish_time,
           summary="follow the kinematic model, corrupted by run.prior_xi_std (prior-based baseline)",
           label="pre-planned"),
    Method("impedance", _build_impedance, station=_impedance_station, finish_time=_own_finish_time,
           summary="Cartesian impedance pull along the preliminary direction", label="impedance"),
):
    register_method(_m)
del _m
