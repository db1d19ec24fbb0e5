"""The README and the pages under docs/ stay true: the layout names every module, script and plot
(and each module's layer as tests/test_layers.py has it), every flag the command-line reference
shows exists, every link between them resolves, and the README stays a front door (≤ 300 lines)."""

import re
from pathlib import Path

from scripts import load_script


ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
"""The README and the documentation pages (docs/*.md)."""


def _section(title: str) -> str:
    """The section ``## title`` of the README or of the page that has it."""
    for page in PAGES:
        m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", page.read_text(), re.S | re.M)
        if m:
            return m.group(1)
    raise AssertionError(f"neither the README nor a page under docs/ has a section {title!r}")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_the_readme_is_a_front_door():
    lines = README.splitlines()
    assert len(lines) <= 300, f"README has {len(lines)} lines"
    assert lines[0] == "# tacman_drake" and "make demo" in README and "make test" in README
    assert re.search(r"^!\[.+\]\(docs/figures/.+\.png\)", README, re.M), "no picture"


def test_every_link_between_the_pages_resolves():
    checked = 0
    for page in PAGES:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if target.startswith(("http://", "https://")):
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            assert dest.exists(), f"{page.relative_to(ROOT)} links to {target}, which does not exist"
            if anchor and dest.suffix == ".md":
                slugs = {_slug(h) for h in re.findall(r"^#{1,4} (.*)$", dest.read_text(), re.M)}
                assert anchor in slugs, f"{page.relative_to(ROOT)} links to {target}: no such heading"
            checked += 1
    assert checked > 40


def _code_block(text: str) -> str:
    m = re.search(r"^```\n(.*?)^```", text, re.S | re.M)
    assert m, "no code block"
    return m.group(1)


def _layout() -> dict:
    rows = {}
    for line in _code_block(_section("Layout")).splitlines():
        if line.strip():
            path, layer, _ = line.split(None, 2)
            rows[path] = layer
    return rows


def _layers():
    return load_script(ROOT / "tests" / "test_layers.py", "test_layers")


def test_layout_lists_every_file_and_only_files_that_exist():
    rows = _layout()
    for path in rows:
        assert (ROOT / path).exists(), f"README layout names {path}, which does not exist"
    expected = set()
    for f in (ROOT / "tacman_drake").rglob("*.py"):
        rel = f.relative_to(ROOT).as_posix()
        if f.name == "__init__.py" or "/lcmtypes/" in rel:
            continue
        expected.add(rel)
    for folder in ("diagrams", "analysis"):
        expected |= {f.relative_to(ROOT).as_posix() for f in (ROOT / folder).glob("*.py")
                     if f.name != "__init__.py"}
    missing = sorted(expected - set(rows))
    assert not missing, f"README layout does not list: {missing}"
    for folder in ("tacman_drake/lcmtypes/", "tacman_drake/scenarios/", "models/", "tests/"):
        assert folder in rows, folder


def test_layout_layers_match_the_spine_test():
    layer_of = _layers().LAYER_OF
    for path, layer in _layout().items():
        if not path.startswith("tacman_drake/") or layer == "-":
            continue
        module = path[len("tacman_drake/"):].removesuffix(".py").rstrip("/").replace("/", ".")
        assert module in layer_of, f"{path}: not in tests/test_layers.py's LAYERS"
        assert int(layer) == layer_of[module], \
            f"{path}: the layout says layer {layer}, the spine {layer_of[module]}"


def _flags(argv: list) -> set:
    """The long options a subcommand's parser knows (argparse, from the CLI itself)."""
    from tacman_drake import cli

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    p = sub.choices[argv[0]]
    return {s for a in p._actions for s in a.option_strings}


def test_every_flag_in_the_command_line_reference_exists():
    block = _code_block(_section("Command line"))
    checked = 0
    for line in block.splitlines():
        line = line.split("  #")[0]
        words = line.split()
        if not words:
            continue
        if words[0] == "tacman-drake":
            command = words[1]
            known = _flags([command])
        elif words[0] != "python" and not words[0].startswith("["):
            continue
        if words[0] == "python":
            continue  # the analysis scripts: checked by their own tests
        for flag in re.findall(r"(?<![\w-])(--[a-z][\w-]*)", line):
            assert flag in known, \
                f"the reference shows {flag} for `tacman-drake {command}`, which has no such option"
            checked += 1
    assert checked > 30


def test_the_quick_start_script_opens_the_drawer(tmp_path):
    """The README's own diagram script, run as a user would: it prints the drawer's opening."""
    import subprocess
    import sys

    m = re.search(r"^```python\n(.*?)^```", _section("Quick start: your own diagram"), re.S | re.M)
    assert m, "no python block in Quick start"
    script = tmp_path / "quick.py"
    script.write_text(m.group(1))
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    opened = float(re.search(r"drawer open (\d+) mm", proc.stdout).group(1))
    assert opened >= 250.0, proc.stdout  # the paper's success: 0.25 m
    quoted = re.search(r"# (\d+) mm: 0.25 m", m.group(1))  # what the script's comment says it prints
    assert quoted and opened == float(quoted.group(1)), proc.stdout  # deterministic: to the mm


def test_the_scenario_example_loads_and_its_errors_are_as_shown(tmp_path):
    from tacman_drake.catalog import load_scenario
    from tacman_drake.scenario import ScenarioError

    text = _section("Scenarios")
    m = re.search(r"^```yaml\n(.*?)^```", text, re.S | re.M)
    path = tmp_path / "my_drawer.yaml"
    path.write_text(m.group(1))
    s = load_scenario(str(path))
    assert (s.name, s.grasp.force, s.object.handle.mu, s.perturb.noise_mm) == ("my_drawer", 12.0, 0.6, 0.05)
    assert s.gripper.gel.hydroelastic_modulus == 1.5e5 and s.gripper.gel.shear_stiffness == 4000.0
    for body, shown in (("object:\n  handle: {muu: 0.6}\n", "unknown field 'object.handle.muu'"),
                        ("grasp: {force: strong}\n", "grasp.force: expected a number, got 'strong'")):
        assert shown in " ".join(text.split())  # the README wraps lines
        try:
            load_scenario(data=body)
        except ScenarioError as e:
            assert shown in str(e)
        else:
            raise AssertionError(f"{body!r} loaded")


def test_the_quick_start_wiring_is_build_episode_diagrams():
    """The README's diagram, with a scenario whose grasp, perturbation and sensor differ from the
    defaults, drives the controller exactly as ``build_episode_diagram`` does: the same state
    vector after 1 s (grasp ramp, squeeze and the first pull), bit for bit."""
    import numpy as np

    from tacman_drake.catalog import load_scenario
    from tacman_drake.evaluation import build_episode_diagram
    from pydrake.systems.analysis import Simulator

    overlays = ["grasp.force=12", "grasp.ramp_time=0.5", "perturb.direction_deg=30",
                "sensor.profile=gelsight_mini"]
    m = re.search(r"^```python\n(.*?)^```", _section("Quick start: your own diagram"), re.S | re.M)
    code = m.group(1)
    assert 'load_scenario("drawer")' in code and "simulator.AdvanceTo(15.0)" in code
    code = code.replace('load_scenario("drawer")', f'load_scenario("drawer", overlays={overlays!r})')
    code = code.split("simulator.AdvanceTo(15.0)")[0] + "simulator.AdvanceTo(1.0)\n"
    ns = {}
    exec(compile(code, "README quick start", "exec"), ns)
    readme = ns["tacman"].GetOutputPort("state").Eval(ns["tacman"].GetMyContextFromRoot(
        ns["simulator"].get_context()))

    diagram, _, controller, _ = build_episode_diagram(load_scenario("drawer", overlays=overlays), "tacman")
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    built = controller.GetOutputPort("state").Eval(controller.GetMyContextFromRoot(simulator.get_context()))
    assert np.array_equal(readme, built, equal_nan=True)
    force = ns["tacman"].GetOutputPort("grasp_force").Eval(
        ns["tacman"].GetMyContextFromRoot(ns["simulator"].get_context()))
    assert force[0] <= 12.0  # the scenario's squeeze, not the default 16 N


def test_the_architecture_pages_method_example_runs():
    """docs/architecture.md's "adding a fifth method" script, run as it stands: it registers a
    method, runs an episode with it and prints the record's termination and progress."""
    import subprocess
    import sys

    text = (ROOT / "docs" / "architecture.md").read_text()
    blocks = [b for b in re.findall(r"^```python\n(.*?)^```", text, re.S | re.M) if "register_method(" in b]
    assert len(blocks) == 1, "one method-registration script in docs/architecture.md"
    proc = subprocess.run([sys.executable, "-c", blocks[0]], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    termination, progress = proc.stdout.split()[-2:]
    assert termination == "completed" and abs(float(progress)) < 1e-3, proc.stdout
