"""The models (models/ at the top of the source tree, tacman_drake/models/ in the wheel) are found
through Drake's PackageMap (package://tacman_drake/...): a user's SDFormat can include them, and a
built wheel installed outside the source tree runs."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import MultibodyPlant

from tacman_drake import resources
from tacman_drake.resources import (GEN3_URL, MODELS_CANDIDATES, MODELS_DIR, PACKAGE_XML, add_package,
                                    model_path)

ROOT = Path(__file__).resolve().parents[1]


def test_package_url_resolves_inside_the_package():
    package_map = PackageMap.MakeEmpty()
    add_package(package_map)
    add_package(package_map)  # twice is harmless
    assert Path(package_map.GetPath("tacman_drake")).resolve() == MODELS_DIR
    assert PACKAGE_XML.parent == MODELS_DIR and model_path("gen3/gen3.sdf").is_file()
    with pytest.raises(FileNotFoundError, match="no model"):
        model_path("gen3/nope.sdf")


def test_a_checkout_finds_the_top_level_models_and_a_broken_install_names_both_places(monkeypatch, tmp_path):
    assert MODELS_CANDIDATES == (ROOT / "tacman_drake" / "models", ROOT / "models")
    assert MODELS_DIR == ROOT / "models"  # a checkout or an editable install; the wheel: the first
    monkeypatch.setattr(resources, "MODELS_DIR", tmp_path)
    for call in (lambda: add_package(PackageMap.MakeEmpty()), lambda: model_path("gen3/gen3.sdf")):
        with pytest.raises(FileNotFoundError, match="in neither") as error:
            call()
        assert all(str(c) in str(error.value) for c in MODELS_CANDIDATES)


def test_a_users_sdformat_includes_the_arm_by_package_url():
    plant = MultibodyPlant(0.001)
    parser = Parser(plant)
    add_package(parser)
    instances = parser.AddModelsFromString(f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="my_cell">
  <include><name>arm</name><uri>{GEN3_URL}</uri></include>
</model></sdf>""", "sdf")
    assert [plant.GetModelInstanceName(i) for i in instances] == ["my_cell", "my_cell::arm"]
    plant.Finalize()
    revolute = [plant.get_joint(j) for j in plant.GetJointIndices()
                if plant.get_joint(j).type_name() == "revolute"]
    assert len(revolute) == 7


def test_an_installed_wheel_runs_from_another_folder(tmp_path):
    """pip builds the wheel; its files are installed into a folder of their own (what a fresh
    venv's site-packages holds), and from a temporary folder the CLI lists the scenarios and runs
    a 1 s episode — the arm model found inside the installed package. (.ci/run also installs the
    wheel with its dependencies into a fresh venv.)"""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(wheels), str(ROOT)], check=True, capture_output=True, timeout=300)
    (wheel,) = wheels.glob("tacman_drake-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for needed in ("tacman_drake/models/package.xml", "tacman_drake/models/gen3/gen3.sdf",
                   "tacman_drake/scenarios/drawer.yaml"):
        assert needed in names
    # pyproject.toml lists the packages (models/ is mapped into tacman_drake.models): every module
    # and every model file is in the wheel, the models where the package's own folder would be.
    modules = {f.relative_to(ROOT).as_posix() for f in (ROOT / "tacman_drake").rglob("*.py")}
    models = {"tacman_drake/" + f.relative_to(ROOT).as_posix() for f in (ROOT / "models").rglob("*")
              if f.is_file()}
    assert not (modules | models) - set(names), sorted((modules | models) - set(names))
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
                    str(wheel)],
                   check=True, capture_output=True, timeout=300)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    where = subprocess.run([sys.executable, "-c", "import tacman_drake; print(tacman_drake.__file__)"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, check=True)
    assert where.stdout.strip().startswith(str(site))
    listing = subprocess.run([sys.executable, "-m", "tacman_drake.cli", "scenarios"], cwd=elsewhere, env=env,
                             capture_output=True, text=True, timeout=300)
    assert listing.returncode == 0, listing.stderr[-2000:]
    assert "cabinet_bottom" in listing.stdout and "suite robust" in listing.stdout
    run = subprocess.run([sys.executable, "-m", "tacman_drake.cli", "run", "drawer", "--simulation_time", "1",
                          "--json", "--quiet"], cwd=elsewhere, env=env, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 1, run.stderr[-2000:]  # 1 s does not open the drawer: exit 1, a record
    record = run.stdout.splitlines()[-1]
    assert '"sim_time_s": 1.0' in record
    assert '"git_commit": "unknown"' in record  # an installed copy is no checkout (tmp_path may sit in one)
