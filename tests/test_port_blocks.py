"""Every ``.. pydrake_system::`` port block the documentation shows is the system's real ports.

The blocks are docstrings (Drake's convention), drawn by ``docs/_ext/pydrake_system_block.py`` in
the API reference. Here each of our systems in the episode diagrams (every method, with the
pre-processing step), the station itself and the LCM boundary's translators is
compared with its block: the same input ports and output ports, in declaration order.
"""

import inspect
import re

import pytest
import yaml

from tacman_drake import hardware
from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import build_episode_diagram
from tacman_drake.methods import method_names
from tacman_drake.station import MakeTacManStation, station_info

from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram

import tacman_drake.station as station_module


def port_block(doc: str):
    """(name, inputs, outputs) of the first ``.. pydrake_system::`` block of ``doc``, or None."""
    doc = inspect.cleandoc(doc or "")
    m = re.search(r"^( *)\.\. pydrake_system::\n\n((?:\1    .*\n?|\n)+)", doc, re.M)
    if not m:
        return None
    spec = yaml.safe_load(inspect.cleandoc("\n".join(ln for ln in m.group(2).splitlines())))
    strip = [re.sub(r"\s*\(optional\)$", "", str(p)) for p in spec.get("input_ports") or []]
    return spec["name"], strip, [str(p) for p in spec.get("output_ports") or []]


def ports(system):
    return ([system.get_input_port(i).get_name() for i in range(system.num_input_ports())],
            [system.get_output_port(i).get_name() for i in range(system.num_output_ports())])


def subsystems(diagram):
    for system in diagram.GetSystems():
        yield system
        if isinstance(system, Diagram):
            yield from subsystems(system)


def scenario_with_everything():
    return load_scenario("drawer", overlays=[{"preprocess.enabled": True}])


def test_the_block_parser_reads_a_block():
    doc = """A system.

    .. pydrake_system::

        name: Thing
        input_ports:
        - u
        - v (optional)
        output_ports:
        - y

    More text.
    """
    assert port_block(doc) == ("Thing", ["u", "v"], ["y"])
    assert port_block("no block here") is None


@pytest.fixture(scope="module")
def episode_systems():
    """{class name: [system, ...]} over the episode diagrams of every registered method."""
    found = {}
    for method in method_names():
        diagram, *_ = build_episode_diagram(scenario_with_everything(), method)
        for system in subsystems(diagram):
            found.setdefault(type(system).__name__, []).append(system)
    return found


def test_every_documented_system_of_an_episode_has_the_ports_its_block_shows(episode_systems):
    checked = []
    for name, systems in episode_systems.items():
        block = port_block(type(systems[0]).__doc__)
        if block is None or not type(systems[0]).__module__.startswith("tacman_drake"):
            continue  # Drake's own systems document themselves
        for system in systems:
            assert ports(system) == (block[1], block[2]), f"{name}: the docstring's block disagrees"
        checked.append(name)
    # the methods, the sensor, the pre-processing step, the evaluator and the arm's commander
    assert {"TacManController", "TacManServo", "PreplannedController", "ImpedancePullController",
            "GelSightSensor", "TactilePreprocessor", "EpisodeEvaluator", "ArmPoseCommander"} <= set(checked)


def test_a_wrong_block_is_caught(episode_systems):
    servo = episode_systems["TacManServo"][0]
    _, inputs, outputs = port_block(type(servo).__doc__)
    assert ports(servo) != (inputs, outputs[:-1])  # one output left out of the block: caught


def test_the_station_has_the_ports_its_module_block_shows():
    station = MakeTacManStation(load_scenario("drawer"))
    name, inputs, outputs = port_block(station_module.__doc__)
    assert station.get_name() == name
    assert ports(station) == (inputs, outputs)


def test_the_lcm_translators_have_the_ports_their_blocks_show():
    info = station_info(MakeTacManStation(load_scenario("drawer")))
    systems = [hardware.TactileFrameEncoder(49), hardware.TactileFrameDecoder(49),
               hardware.GripperStateEncoder(), hardware.GripperStateDecoder(),
               hardware.GripperCommandEncoder(),
               hardware.GripperCommandDecoder(RigidTransform(info.X_WG0))]
    for system in systems:
        block = port_block(type(system).__doc__)
        assert block is not None, f"{type(system).__name__} has no port block"
        assert ports(system) == (block[1], block[2]), type(system).__name__
