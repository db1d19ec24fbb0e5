"""The package's spine: every module sits in one layer and imports (at the top or inside a
function) only modules of its own layer or below — no cycles, none dodged by a lazy import — and
the bottom layer (what analysis/ and the batch store use) never loads pydrake.

The layers, bottom up (README "Layout"):

0. pure: schema, io, validation, categories, frames, marker_filter, perturb, contact, articulation,
   episode_log, state_codec, gel_field, gel_layer, resources, lcm_hub, lcmtypes, batch.store /
   tables / runner — no pydrake at import time;
1. params and objects: the methods' parameter dataclasses, gripper (gel params + SDFormat),
   objects (params, SDFormat, kinematics);
2. scenario: the dataclasses and their YAML; overlay (dotted-path fields laid over a scenario);
3. systems: sensor, preprocess, proximity, the methods (tactile, controller, servo, baselines, impedance) and
   their registry (methods: pydrake-free at import, its builders import the systems), the evaluator, priors,
   arm (IK, the pose commander), station;
4. library and catalog (families, playboards, reachability, resolving a name);
5. episode and rigs: evaluation, bench, hardware, studies;
6. batch users: batch.suite (eval), batch.sweep, batch.experiments;
7. cli.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "tacman_drake"

LAYERS = [
    ["schema", "io", "validation", "categories", "frames", "marker_filter", "perturb", "contact",
     "articulation", "path_motion", "episode_log", "state_codec",
     "gel_field", "gel_layer", "resources", "lcm_hub", "lcmtypes", "lcmtypes.tacman_lcm",
     "lcmtypes.tacman_lcm.tactile_frame", "lcmtypes.tacman_lcm.gripper_state",
     "lcmtypes.tacman_lcm.gripper_command",
     "batch", "batch.store", "batch.tables", "batch.runner"],
    ["params", "gripper", "objects.sdf_text", "objects.handle", "objects.curves", "objects.playboard",
     "objects.playboard_model", "objects.params", "objects.articulated", "objects.kinematics", "objects"],
    ["scenario", "overlay"],
    ["proximity", "sensor", "preprocess", "baselines", "impedance", "tactile", "controller", "servo",
     "methods", "evaluator", "priors", "arm", "replay", "station"],
    ["library", "catalog"],
    ["evaluation", "bench", "hardware", "studies", "studies.slip", "studies.fem", "studies.fem_slip",
     "studies.partial_slip"],
    ["batch.suite", "batch.sweep", "batch.experiments"],
    ["cli"],
]
LAYER_OF = {m: k for k, layer in enumerate(LAYERS) for m in layer}
PURE = LAYERS[0]


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict:
    return {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _imports(name: str, path: Path) -> set:
    """Package modules ``name`` imports anywhere in its source (top level or in functions)."""
    out = set()
    known = _modules()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")[: len(name.split(".")) - node.level + (path.name == "__init__.py")]
                mod = ".".join(base + ([node.module] if node.module else []))
                mod = "tacman_drake" + ("." + mod if mod else "")
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" for a in node.names] + [mod]
        else:
            continue
        for t in targets:
            if t == "tacman_drake" or not t.startswith("tacman_drake."):
                continue
            rel = t[len("tacman_drake."):]
            while rel and rel not in known:
                rel = rel.rpartition(".")[0]
            if rel and rel != name:
                out.add(rel)
    return out


def test_every_module_has_a_layer():
    missing = sorted(set(_modules()) - set(LAYER_OF) - {""})
    assert not missing, f"modules in no layer (add them to LAYERS and the README): {missing}"
    stale = sorted(set(LAYER_OF) - set(_modules()))
    assert not stale, f"LAYERS names modules that do not exist: {stale}"


def test_no_module_imports_a_higher_layer():
    bad = []
    for name, path in _modules().items():
        if not name:
            continue
        for dep in sorted(_imports(name, path)):
            if LAYER_OF[dep] > LAYER_OF[name]:
                bad.append(f"{name} (layer {LAYER_OF[name]}) imports {dep} (layer {LAYER_OF[dep]})")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    graph = {n: _imports(n, p) for n, p in _modules().items() if n}
    state: dict = {}

    def visit(n, stack):
        state[n] = 1
        for d in graph[n]:
            if state.get(d) == 1:
                pytest.fail("import cycle: " + " → ".join(stack[stack.index(d):] + [d]))
            if d not in state:
                visit(d, stack + [d])
        state[n] = 2

    for n in graph:
        if n not in state:
            visit(n, [n])


def test_fresh_interpreter_imports_in_layer_order():
    """One interpreter imports every module bottom-up; after each, no module of a higher layer
    is loaded, and nothing of layer 0 loads pydrake."""
    code = f"""
import importlib, sys
LAYERS = {LAYERS!r}
LAYER_OF = {{m: k for k, layer in enumerate(LAYERS) for m in layer}}
for k, layer in enumerate(LAYERS):
    for m in layer:
        importlib.import_module("tacman_drake." + m)
        loaded = [n[len("tacman_drake."):] for n in sys.modules if n.startswith("tacman_drake.")]
        above = sorted(n for n in loaded if LAYER_OF.get(n, -1) > k)
        assert not above, f"importing {{m}} (layer {{k}}) loaded {{above}}"
        if k == 0:
            assert "pydrake" not in sys.modules, f"{{m}} loaded pydrake"
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]


def _private_imports(tree: ast.AST, where: str) -> list:
    """``from tacman_drake.X import _name`` (or a relative one) and ``module._name`` on an imported
    package module, as "file:line: what"."""
    out, modules = [], set()
    for node in ast.walk(tree):
        ours = isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith(PKG.name))
        if ours:
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    out.append(f"{where}:{node.lineno}: imports {node.module}.{alias.name}")
                modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            modules |= {(a.asname or a.name).split(".")[0] for a in node.names if a.name.startswith(PKG.name)}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules
                and node.attr.startswith("_") and not node.attr.startswith("__")):
            out.append(f"{where}:{node.lineno}: reads {node.value.id}.{node.attr}")
    return out


def test_no_module_imports_another_modules_private_name():
    bad = []
    for name, path in _modules().items():
        if not name.startswith("lcmtypes"):  # lcm-gen's output reads its own classes' private names
            bad += _private_imports(ast.parse(path.read_text(encoding="utf-8")), path.name)
    assert not bad, "\n".join(bad)


def test_the_private_import_check_finds_one():
    tree = ast.parse("from tacman_drake.arm import _hidden\nfrom tacman_drake import arm\narm._other()\n")
    assert _private_imports(tree, "x.py") == ["x.py:1: imports tacman_drake.arm._hidden",
                                              "x.py:3: reads arm._other"]
