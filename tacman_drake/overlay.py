"""Scenario overlays: a few fields of a scenario set by dotted path, typed and laid over a base
scenario by the same loader as a scenario file — the overlay language of
:func:`tacman_drake.catalog.load_scenario` (``overlays=``), the one way a scenario is made.

``{"gripper.gel.mu": 0.6}`` is the YAML overlay ``{gripper: {gel: {mu: 0.6}}}``; :func:`lay` lays
it over a base with ``yaml_load_typed(schema=Scenario, data=..., defaults=base)`` (not validated:
``load_scenario`` validates after its last overlay). :func:`parse_set` reads the command line's
``PATH=v1,v2,...`` (each value typed as YAML for the field it names). Used by ``tacman-drake
sweep`` (a grid of overlays), ``eval --set`` (one overlay on every episode) and ``run --set``.
"""

import copy
import json
import typing
from typing import Any, Optional

from tacman_drake.scenario import Scenario, ScenarioError, schema_fields

SHORTHANDS = {"gel": "gripper.gel"}
"""Path prefixes accepted as shorthand (``Scenario.gel`` is ``Scenario.gripper.gel``)."""



class OverlayError(ScenarioError):
    """A bad overlay (path, value, or the scenario it makes); the message names what is wrong.
    A ScenarioError (a ValueError): what ``load_scenario`` raises is one exception family."""


# ---------------------------------------------------------------------------------------------
# Paths and values


def canonical_path(path: str) -> str:
    """Expands a shorthand prefix: ``gel.mu`` → ``gripper.gel.mu``."""
    head, _, rest = path.partition(".")
    if head in SHORTHANDS:
        return SHORTHANDS[head] + ("." + rest if rest else "")
    return path


def _unwrap_optional(tp):
    """(inner type, optional?) for ``Optional[X]``; (tp, False) otherwise."""
    if typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(args) < len(typing.get_args(tp)):
            return args[0], True
    return tp, False


def _type_name(tp) -> str:
    inner, optional = _unwrap_optional(tp)
    if typing.get_origin(inner) is list:
        (item,) = typing.get_args(inner) or (Any,)
        name = f"list of {getattr(item, '__name__', item)}"
    else:
        name = getattr(inner, "__name__", str(inner))
    return f"{name} or null" if optional else name


def field_type(path: str):
    """The declared type of the leaf field at dotted ``path`` (shorthand accepted).

    Raises OverlayError for an unknown field (naming it and the fields known at that level), for a
    path that continues past a leaf, and for a path to a nested group of fields (not a leaf).
    """
    full = canonical_path(path.strip())
    if not full:
        raise OverlayError("empty field path")
    names = full.split(".")
    schema = Scenario
    for depth, name in enumerate(names):
        where = ".".join(names[: depth + 1])
        fields = schema_fields(_unwrap_optional(schema)[0])
        if not fields:
            parent = ".".join(names[:depth])
            raise OverlayError(f"{parent!r} is a {_type_name(schema)} field, it has no field {name!r}")
        if name not in fields:
            raise OverlayError(f"unknown field {where!r} (known: {', '.join(fields)})")
        schema = fields[name]
    sub = schema_fields(_unwrap_optional(schema)[0])
    if sub:
        raise OverlayError(f"{full!r} is a group of fields, not a value; sweep one of its fields: "
                         f"{', '.join(full + '.' + k for k in sub)}")
    return schema


def overlay(cell: dict) -> dict:
    """``{"gripper.gel.mu": 0.6}`` → ``{"gripper": {"gel": {"mu": 0.6}}}``: the YAML overlay of a
    cell (paths canonical)."""
    tree: dict = {}
    for path, value in cell.items():
        names = canonical_path(path).split(".")
        node = tree
        for name in names[:-1]:
            node = node.setdefault(name, {})
        node[names[-1]] = value
    return tree


def load_overlay(base: Scenario, text: str) -> Scenario:
    """``base`` with the YAML ``text`` laid over it by ``yaml_load_typed(schema=Scenario,
    data=text, defaults=base)`` — the same loader and type checks as a scenario file; fields the
    overlay does not name keep ``base``'s values. ``base`` itself is not modified."""
    from pydrake.common.yaml import yaml_load_typed

    return yaml_load_typed(schema=Scenario, data=text, defaults=base)


def _get(scenario: Scenario, path: str):
    target = scenario
    for name in canonical_path(path).split("."):
        target = getattr(target, name)
    return target


def parse_value(path: str, tp, text: str):
    """Types one command-line value for the field at ``path`` the way a scenario file would:
    ``PATH: TEXT`` is loaded as a YAML overlay onto the defaults (:func:`load_overlay`) and the
    field read back. OverlayError names the path, the value and the field's type."""
    import yaml

    raw = text.strip()
    names = canonical_path(path).split(".")
    doc = raw or "''"
    for name in reversed(names):
        doc = "{" + name + ": " + doc + "}"
    try:
        yaml.safe_load(doc)
        value = _get(load_overlay(Scenario(), doc), path)
    except yaml.YAMLError as e:
        raise OverlayError(f"{path}={raw!r}: not a YAML value ({str(e).splitlines()[0]})") from None
    except TypeError:  # a scalar where the loader iterates a list
        raise OverlayError(f"{path}={raw!r}: expected a list in brackets, e.g. [0, 0, -1] "
                         f"(field type: {_type_name(tp)})") from None
    except (RuntimeError, ValueError) as e:
        raise OverlayError(f"{path}={raw!r}: {e} (field type: {_type_name(tp)})") from None
    if not raw:
        raise OverlayError(f"{path}: empty value (field type: {_type_name(tp)})")
    return copy.deepcopy(value)


def _split_top_level(text: str) -> list:
    """Splits on commas outside brackets: ``1,[0,0,-1],2`` → ``['1', '[0,0,-1]', '2']``."""
    parts, depth, start = [], 0, 0
    for k, ch in enumerate(text):
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
            if depth < 0:
                raise OverlayError(f"unbalanced ']' in {text!r}")
        elif ch == "," and depth == 0:
            parts.append(text[start:k])
            start = k + 1
    if depth:
        raise OverlayError(f"unbalanced '[' in {text!r}")
    parts.append(text[start:])
    return parts


def parse_set(arg: str) -> tuple:
    """``"PATH=v1,v2,..."`` → ``(canonical path, [typed values])``.

    Raises OverlayError (naming the argument) for a missing ``=``, an unknown or non-leaf path, a
    value that does not parse for the field's type, no values, or a repeated value.
    """
    if "=" not in arg:
        raise OverlayError(f"--set {arg!r}: expected PATH=VALUE, or PATH=v1,v2,... for a sweep "
                           "(e.g. grasp.force=12)")
    raw_path, _, raw_values = arg.partition("=")
    raw_path = raw_path.strip()
    try:
        tp = field_type(raw_path)
        path = canonical_path(raw_path)
        if not raw_values.strip():
            raise OverlayError(f"{path}: no values given")
        values = [parse_value(path, tp, v) for v in _split_top_level(raw_values)]
    except OverlayError as e:
        raise OverlayError(f"--set {arg}: {e}") from None
    seen = set()
    for v in values:
        token = json.dumps(v)
        if token in seen:
            raise OverlayError(f"--set {arg}: value {format_value(v)} given twice")
        seen.add(token)
    return path, values


def single_values(args: list, command: str) -> dict:
    """``--set PATH=VALUE ...`` of a command that takes one value per field (``command`` names it
    in the error) → ``{canonical path: value}``; OverlayError as :func:`parse_set`, ValueError for
    a grid of values or a field given twice."""
    cell = {}
    for arg in args:
        path, values = parse_set(arg)
        if len(values) != 1:
            raise ValueError(f"--set {arg}: {command} takes one value per field "
                             "(a grid is tacman-drake sweep's)")
        if path in cell:
            raise ValueError(f"--set: {path} given twice")
        cell[path] = values[0]
    return cell


def lay(base: Scenario, cell: dict) -> Scenario:
    """``base`` with the cell ``{path: value, ...}`` laid over it as one YAML overlay
    (:func:`load_overlay`): a new scenario, not validated; ``base`` is not modified. OverlayError
    for an unknown or non-leaf path (as :func:`field_type`) and, naming the cell, for a value the
    loader rejects."""
    import yaml

    for path in cell:
        field_type(path)
    try:
        return load_overlay(base, yaml.safe_dump(overlay(cell), default_flow_style=True))
    except (RuntimeError, TypeError, ValueError, yaml.YAMLError) as e:
        raise OverlayError(f"cell {format_cell(cell)}: {e}") from None


def format_value(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def format_cell(cell: dict, seed: Optional[int] = None) -> str:
    text = " ".join(f"{p}={format_value(v)}" for p, v in cell.items())
    if seed is not None:
        text += f" seed={seed}"
    return text or "(defaults)"
