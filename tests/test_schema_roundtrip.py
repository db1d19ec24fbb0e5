"""Every field of Scenario survives YAML: written with a non-default value, loaded back equal."""

import dataclasses
import typing

import pytest
from pydrake.multibody.plant import MultibodyPlantConfig

from tacman_drake.scenario import Scenario, scenario_to_dict, scenario_to_yaml
from tacman_drake.catalog import load_scenario


def _changed(value, tp):
    """A value of type ``tp`` different from ``value`` (the schema's, not a valid scenario's)."""
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        (inner,) = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return _changed(_example(inner), inner) if typing.get_origin(inner) is list else _example(inner)
        return _changed(value, inner)
    if origin is list:
        (item,) = typing.get_args(tp)
        if not value:
            return [_example(item)]
        return [_changed(v, item) for v in value]
    if tp is bool:
        return not value
    if tp is int:
        return value + 1
    if tp is float:
        return value + 0.25
    if tp is str:
        return value + "_x"
    if dataclasses.is_dataclass(tp) or tp is MultibodyPlantConfig:
        return _change_all(value)
    raise AssertionError(f"no rule for {tp!r}")


def _example(tp):
    if typing.get_origin(tp) is list:
        (item,) = typing.get_args(tp)
        return [_example(item), _example(item)]
    return {float: 0.5, int: 3, str: "x", bool: True}[tp]


def _fields(obj):
    if dataclasses.is_dataclass(obj):
        hints = typing.get_type_hints(type(obj))
        return [(f.name, hints[f.name]) for f in dataclasses.fields(obj)]
    return [(f.name, f.type) for f in type(obj).__fields__]


def _change_all(obj):
    out = type(obj)() if not dataclasses.is_dataclass(obj) else dataclasses.replace(obj)
    for name, tp in _fields(obj):
        setattr(out, name, _changed(getattr(obj, name), tp))
    return out


def _leaves(d, prefix=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else k)
    else:
        yield prefix, d


def test_every_field_round_trips_with_a_non_default_value():
    default = Scenario()
    changed = _change_all(default)
    # Every leaf differs from its default: the test covers the whole schema.
    same = [k for (k, a), (_, b) in zip(_leaves(scenario_to_dict(changed)),
                                        _leaves(scenario_to_dict(default)))
            if a == b]
    assert same == []
    text = scenario_to_yaml(changed)
    loaded = load_scenario(text=text, validate=False)
    assert scenario_to_dict(loaded) == scenario_to_dict(changed)


def test_optional_list_field_loads():
    s = load_scenario(text="object:\n  kind: cabinet_left\n  handle_offset: [-0.06, 0.0]\n")
    assert s.object.handle_offset == [-0.06, 0.0]


def test_default_scenario_round_trips_and_validates():
    s = load_scenario(text=scenario_to_yaml(Scenario()))
    assert scenario_to_dict(s) == scenario_to_dict(Scenario())


def test_schema_only_load_still_rejects_unknown_fields():
    with pytest.raises(ValueError, match="perturb.bogus"):
        load_scenario(text="perturb:\n  bogus: 1\n", validate=False)
