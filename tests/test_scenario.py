"""Tests for tacman_drake.scenario (typed YAML scenarios).

Run: make test   (or: .venv/bin/python -m pytest tests/test_scenario.py -q)
"""

import json
import math

import pytest

from tacman_drake.objects import OBJECT_KINDS
from tacman_drake.catalog import load_scenario
from tacman_drake.scenario import (
    SCENARIO_DIR,
    Scenario,
    ScenarioError,
    builtin_scenarios,
    scenario_to_dict,
)


# ---------------------------------------------------------------------------
# Built-ins and defaults.


def test_builtin_scenarios_listed():
    names = builtin_scenarios()
    assert names == sorted(names)
    assert {"drawer", "cabinet_left"} <= set(names)
    assert names == sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


@pytest.mark.parametrize("name", builtin_scenarios())
def test_every_builtin_loads_and_validates(name):
    scenario = load_scenario(name)
    assert isinstance(scenario, Scenario)
    scenario.validate()  # does not raise
    assert scenario.name == name
    assert scenario.object.kind in OBJECT_KINDS
    # The built-in file, loaded by path, gives the same scenario.
    by_path = load_scenario(str(SCENARIO_DIR / f"{name}.yaml"))
    assert scenario_to_dict(by_path) == scenario_to_dict(scenario)


def test_builtin_kinds_match_their_names():
    assert load_scenario("drawer").object.kind == "drawer"
    assert load_scenario("cabinet_left").object.kind == "cabinet_left"


def test_defaults_are_the_paper_values():
    s = Scenario()
    s.validate()
    cfg = s.plant_config
    assert cfg.time_step == pytest.approx(0.003)  # 3 ms since 345012e
    assert cfg.discrete_contact_approximation == "sap"
    assert cfg.contact_model == "hydroelastic_with_fallback"
    assert cfg.contact_surface_representation == "polygon"

    gel = s.gripper.gel
    assert s.gel is gel
    assert gel.hydroelastic_modulus == pytest.approx(2.0e5)
    assert gel.mu == pytest.approx(0.8)
    assert gel.thickness == pytest.approx(0.004)
    assert gel.shear_stiffness == pytest.approx(5000.0)
    assert gel.relaxation_time == pytest.approx(0.01)
    assert (gel.marker_rows, gel.marker_cols) == (7, 7)
    assert gel.marker_spacing == pytest.approx(0.003)
    assert gel.torsional_stiffness is None

    assert s.grasp.force == pytest.approx(16.0)
    assert s.grasp.ramp_time == pytest.approx(0.2)
    assert s.grasp.settle_time == pytest.approx(0.4)
    assert s.grasp.clearance == pytest.approx(0.0015)
    assert list(s.grasp.offset_G) == [0.0, 0.0, 0.0]

    assert s.sensor.period == pytest.approx(0.01)
    assert s.sensor.noise_std == 0.0
    assert s.run.simulation_time == pytest.approx(60.0)
    assert s.run.pull_speed == pytest.approx(0.04)
    assert s.object.kind == "drawer"
    assert len(s.arm.base_xyz) == 3 and len(s.arm.q_nominal) == 7
    assert s.arm.q_nominal[2] == pytest.approx(math.pi)


def test_default_instances_are_independent():
    # default_factory, not shared mutable defaults
    a, b = Scenario(), Scenario()
    a.arm.base_xyz[0] = 99.0
    a.gripper.gel.mu = 0.1
    assert b.arm.base_xyz[0] != 99.0
    assert b.gripper.gel.mu == pytest.approx(0.8)


def test_drawer_builtin_equals_defaults():
    # drawer.yaml only restates defaults
    assert scenario_to_dict(load_scenario("drawer")) == scenario_to_dict(Scenario())


def test_scenario_to_dict_is_json_serialisable():
    d = scenario_to_dict(load_scenario("cabinet_left"))
    text = json.dumps(d)
    assert json.loads(text)["object"]["kind"] == "cabinet_left"
    assert d["plant_config"]["discrete_contact_approximation"] == "sap"
    assert d["gripper"]["gel"]["mu"] == pytest.approx(0.8)


# ---------------------------------------------------------------------------
# Loading YAML text and files; overrides land where they should.

OVERRIDES = """
name: custom
plant_config:
  time_step: 0.001
gripper:
  max_force: 30.0
  gel:
    hydroelastic_modulus: 300000.0
    mu: 1
    torsional_stiffness: 0.25
object:
  kind: cabinet_right
  moving_mass: 3
  handle:
    height: 0.025
grasp:
  force: 12.5
  offset_G: [0.0, 0.002, -0.001]
sensor:
  noise_std: 0.0001
  seed: 4
run:
  simulation_time: 5
"""


def _check_overrides(s: Scenario):
    assert s.name == "custom"
    assert s.plant_config.time_step == pytest.approx(0.001)
    # untouched siblings keep their defaults
    assert s.plant_config.discrete_contact_approximation == "sap"
    assert s.plant_config.contact_model == "hydroelastic_with_fallback"
    assert s.gripper.max_force == pytest.approx(30.0)
    assert s.gripper.finger_length == pytest.approx(0.14)
    assert s.gripper.gel.hydroelastic_modulus == pytest.approx(3.0e5)
    assert s.gripper.gel.mu == pytest.approx(1.0)
    assert s.gripper.gel.torsional_stiffness == pytest.approx(0.25)
    assert s.gripper.gel.thickness == pytest.approx(0.004)
    assert s.object.kind == "cabinet_right"
    assert s.object.moving_mass == pytest.approx(3.0)
    assert s.object.handle.height == pytest.approx(0.025)
    assert s.object.handle.length == pytest.approx(0.12)
    assert s.grasp.force == pytest.approx(12.5)
    assert list(s.grasp.offset_G) == pytest.approx([0.0, 0.002, -0.001])
    assert s.grasp.ramp_time == pytest.approx(0.2)
    assert s.sensor.noise_std == pytest.approx(1e-4)
    assert s.sensor.seed == 4
    assert s.run.simulation_time == pytest.approx(5.0)
    assert s.run.pull_speed == pytest.approx(0.04)


def test_load_from_text():
    _check_overrides(load_scenario(text=OVERRIDES))


def test_text_is_laid_over_the_named_scenario():
    s = load_scenario("cabinet_left", text="object: {kind: cabinet_bottom}")
    assert s.object.kind == "cabinet_bottom" and s.name == "cabinet_left"


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ""])
def test_load_from_file(tmp_path, suffix):
    path = tmp_path / f"my_scene{suffix}"
    path.write_text(OVERRIDES)
    _check_overrides(load_scenario(str(path)))


def test_load_from_pathlike(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("object: {kind: cabinet_left}\n")
    assert load_scenario(path).object.kind == "cabinet_left"


@pytest.mark.parametrize("kind", OBJECT_KINDS)
def test_every_object_kind_loads(kind):
    assert load_scenario(text=f"object: {{kind: {kind}}}").object.kind == kind


def test_null_optional_field():
    s = load_scenario(text="gripper: {gel: {torsional_stiffness: null}}\nobject: {moving_mass: null}")
    assert s.gripper.gel.torsional_stiffness is None
    assert s.object.moving_mass is None


def test_signed_exponent_float():
    s = load_scenario(text="gripper: {gel: {hydroelastic_modulus: 3.0e+5}}")
    assert s.gel.hydroelastic_modulus == pytest.approx(3.0e5)


def test_unsigned_exponent_float():
    # PyYAML (YAML 1.1) reads 3.0e5 as a string; the pre-check must still accept it like Drake.
    s = load_scenario(text="gripper: {gel: {hydroelastic_modulus: 3.0e5}}")
    assert s.gel.hydroelastic_modulus == pytest.approx(3.0e5)


def test_comment_only_document_gives_defaults():
    s = load_scenario(text="# nothing overridden\n")
    assert scenario_to_dict(s) == scenario_to_dict(Scenario())


# ---------------------------------------------------------------------------
# Errors name the field (and the file).


def _error(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(text=text)
    return str(info.value)


def test_scenario_error_is_value_error():
    assert issubclass(ScenarioError, ValueError)


@pytest.mark.parametrize("text, field", [
    ("object: {kindd: 1}", "object.kindd"),
    ("gripper: {gel: {muu: 1}}", "gripper.gel.muu"),
    ("plant_config: {time_stepp: 0.001}", "plant_config.time_stepp"),
    ("object: {handle: {heigth: 0.02}}", "object.handle.heigth"),
    ("nmae: x", "nmae"),
])
def test_unknown_field_is_named(text, field):
    msg = _error(text)
    assert f"'{field}'" in msg
    assert "unknown field" in msg


@pytest.mark.parametrize("text, field", [
    ("gripper: {gel: {mu: abc}}", "gripper.gel.mu"),
    ("gripper: {gel: {mu: true}}", "gripper.gel.mu"),
    ("gripper: {gel: {marker_rows: 7.5}}", "gripper.gel.marker_rows"),
    ("gripper: {gel: {torsional_stiffness: stiff}}", "gripper.gel.torsional_stiffness"),
    ("plant_config: {time_step: fast}", "plant_config.time_step"),
    ("plant_config: {contact_model: 5}", "plant_config.contact_model"),
    ("arm: {base_xyz: [1, a, 2]}", "arm.base_xyz[1]"),
    ("arm: {base_xyz: 1.0}", "arm.base_xyz"),
    ("object: {kind: [drawer]}", "object.kind"),
    ("gripper: 5", "gripper"),
])
def test_wrong_type_is_named(text, field):
    assert f"{field}:" in _error(text)


@pytest.mark.parametrize("text, field", [
    ("gripper: {gel: {mu: -1}}", "gripper.gel.mu"),
    ("gripper: {gel: {hydroelastic_modulus: 0}}", "gripper.gel.hydroelastic_modulus"),
    ("gripper: {finger_length: -0.1}", "gripper.finger_length"),
    ("plant_config: {time_step: 0}", "plant_config.time_step"),
    ("plant_config: {discrete_contact_approximation: tamsi}",
     "plant_config.discrete_contact_approximation"),
    ("object: {handle: {height: -1}}", "object.handle.height"),
    ("object: {travel: 0}", "object.travel"),
    ("arm: {base_xyz: [1, 2]}", "arm.base_xyz"),
    ("arm: {q_nominal: [0, 0, 0]}", "arm.q_nominal"),
    ("grasp: {force: 100}", "grasp.force"),
    ("grasp: {ramp_time: -0.1}", "grasp.ramp_time"),
    ("sensor: {period: 0}", "sensor.period"),
    ("sensor: {noise_std: -1e-4}", "sensor.noise_std"),
    ("run: {simulation_time: 0}", "run.simulation_time"),
])
def test_invalid_value_is_named(text, field):
    assert field in _error(text)


def test_unknown_object_kind():
    msg = _error("object: {kind: wardrobe}")
    assert "object.kind" in msg
    assert "wardrobe" in msg
    for kind in OBJECT_KINDS:
        assert kind in msg


def test_text_errors_name_the_source():
    assert _error("object: {kindd: 1}").startswith("<text>")


@pytest.mark.parametrize("text", ["- 1\n- 2\n", "42\n", "just a string\n"])
def test_non_mapping_root(text):
    assert "expected a mapping" in _error(text)


def test_malformed_yaml_text():
    assert "malformed YAML" in _error("object: {kind: [drawer\n")


def test_malformed_yaml_file_names_path(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("object:\n  kind: drawer\n  handle: {height: 0.02\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)
    assert "malformed YAML" in str(info.value)


def test_bad_field_in_file_names_path_and_field(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("gripper:\n  gel:\n    mu: -1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)
    assert "gripper.gel.mu" in str(info.value)


def test_unknown_builtin_lists_builtins():
    with pytest.raises(ScenarioError) as info:
        load_scenario("no_such_scenario")
    msg = str(info.value)
    assert "no_such_scenario" in msg
    for name in builtin_scenarios():
        assert name in msg


@pytest.mark.parametrize("suffix", [".yaml", ".yml"])
def test_missing_file(tmp_path, suffix):
    path = tmp_path / f"missing{suffix}"
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)
    assert "not found" in str(info.value)


@pytest.mark.parametrize("text, field", [
    ("sensor: {noise_std: .nan}", "sensor.noise_std"),
    ("sensor: {seed: -1}", "sensor.seed"),
])
def test_sensor_noise_and_seed_validated(text, field):
    assert field in _error(text)


def test_the_schema_layer_imports_no_station_and_no_library():
    """scenario.py is dataclasses + YAML: importing it loads neither the station nor the library
    (a name like prismatic_7 is the catalog's to resolve, a layer up)."""
    import subprocess
    import sys

    code = ("import sys, tacman_drake.scenario as s; "
            "print(sorted(m for m in sys.modules if m in ('tacman_drake.station', 'tacman_drake.library', "
            "'tacman_drake.catalog', 'tacman_drake.evaluation')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    import tacman_drake.scenario as schema

    assert not hasattr(schema, "load_scenario_yaml")  # one way in: catalog.load_scenario
    assert load_scenario("prismatic_7").name == "prismatic_7"


def test_every_scenario_field_has_its_docstring():
    """Every field of every dataclass a Scenario holds carries an attribute docstring (what Sphinx
    shows on the API page, with its unit), read from the source."""
    import ast
    import dataclasses
    import inspect
    import textwrap
    import typing

    from tacman_drake.scenario import Scenario

    seen, missing = set(), []

    def walk(cls):
        if cls in seen or not dataclasses.is_dataclass(cls):
            return
        seen.add(cls)
        body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
        documented = {st.target.id for st, nxt in zip(body, body[1:] + [None])
                      if isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name)
                      and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                      and isinstance(nxt.value.value, str)}
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name not in documented:
                missing.append(f"{cls.__name__}.{f.name}")
            for t in (hints[f.name], *typing.get_args(hints[f.name])):
                for u in (t, *typing.get_args(t)):
                    walk(u)

    walk(Scenario)
    assert len(seen) >= 15 and not missing
