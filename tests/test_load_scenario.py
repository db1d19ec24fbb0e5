"""One way in: ``catalog.load_scenario(filename, data, overlays, defaults)`` makes every scenario
(built-in and library names, YAML files and text, dotted overlays in their three forms), its errors
name the file and the field or overlay, and ``resolve_scenario`` resolves an episode's scenario
once (the station and the episode diagram take a resolved one as it is)."""

import numpy as np
import pytest

from tacman_drake import library, perturb
from tacman_drake.catalog import OverlayError, is_resolved, load_scenario, resolve_scenario
from tacman_drake.scenario import SCENARIO_DIR, Scenario, ScenarioError, scenario_hash, scenario_to_dict


# --- names, files, text ----------------------------------------------------------------------


def test_a_builtin_name_is_its_file_and_a_library_name_is_the_library_object():
    assert scenario_hash(load_scenario("cabinet_left")) == scenario_hash(
        load_scenario(SCENARIO_DIR / "cabinet_left.yaml"))
    assert scenario_hash(load_scenario("drawer")) == scenario_hash(Scenario())
    assert scenario_hash(load_scenario("prismatic_7")) == scenario_hash(library.make_scenario("prismatic_7"))
    assert load_scenario("pb3_1").object.kind == "playboard"


def test_no_source_is_the_defaults_and_the_defaults_are_not_modified():
    assert scenario_to_dict(load_scenario()) == scenario_to_dict(Scenario())
    base = load_scenario("cabinet_left")
    s = load_scenario(defaults=base, overlays=["grasp.force=12"])
    assert s.grasp.force == 12.0 and s.object == base.object and base.grasp.force == 16.0
    assert load_scenario(defaults=base) is not base


def test_data_is_yaml_text_laid_over_the_file_and_text_is_its_old_name(tmp_path):
    s = load_scenario(data="grasp: {force: 12.0}")
    assert s.grasp.force == 12.0 and s.name == "drawer"
    assert scenario_hash(load_scenario(text="grasp: {force: 12.0}")) == scenario_hash(s)
    laid = load_scenario("cabinet_left", data="grasp: {force: 12.0}")
    assert laid.grasp.force == 12.0 and laid.object.kind == "cabinet_left"
    path = tmp_path / "scene.yaml"
    path.write_text("name: scene\nobject: {kind: cabinet_right}\n")
    for filename in (path, str(path)):
        s = load_scenario(filename)
        assert (s.name, s.object.kind) == ("scene", "cabinet_right")
    on_defaults = load_scenario(path, defaults=load_scenario("drawer", overlays=["gel.mu=0.6"]))
    assert on_defaults.gel.mu == 0.6 and on_defaults.object.kind == "cabinet_right"
    with pytest.raises(TypeError, match="not both"):
        load_scenario(data="{}", text="{}")


def test_a_library_object_on_defaults():
    s = load_scenario("prismatic_7", defaults=load_scenario(overlays=["gel.mu=0.6"]))
    assert s.gel.mu == 0.6 and s.object == load_scenario("prismatic_7").object


# --- overlays --------------------------------------------------------------------------------


def test_the_three_overlay_forms_make_the_same_scenario():
    as_set = load_scenario("drawer", overlays=["gel.mu=0.6", "controller.direction_G=[0, 0.2, -1]"])
    as_pairs = load_scenario("drawer", overlays=[("gel.mu", 0.6), ("controller.direction_G", [0, 0.2, -1])])
    as_dict = load_scenario("drawer", overlays=[{"gripper.gel.mu": 0.6,
                                                 "controller.direction_G": [0, 0.2, -1]}])
    as_numpy = load_scenario("drawer", overlays=[{"gel.mu": np.float64(0.6),
                                                  "controller.direction_G": np.array([0, 0.2, -1])}])
    assert as_set.gel.mu == 0.6 and as_set.controller.direction_G == [0.0, 0.2, -1.0]
    assert isinstance(as_pairs.controller.direction_G[0], float)  # typed as a scenario file types it
    assert len({scenario_hash(s) for s in (as_set, as_pairs, as_dict, as_numpy)}) == 1
    assert scenario_hash(load_scenario("drawer", overlays="gel.mu=0.6")) == scenario_hash(
        load_scenario("drawer", overlays={"gel.mu": 0.6}))  # one string or dict: one overlay


def test_overlays_apply_in_order_after_the_file():
    s = load_scenario("drawer", data="grasp: {force: 10.0}", overlays=["grasp.force=12", {"grasp.force": 14}])
    assert s.grasp.force == 14.0
    s = load_scenario("drawer", overlays=[("perturb.direction_deg", 20), "sensor.profile=gelsight_mini"])
    assert s.perturb.direction_deg == 20.0 and s.sensor.profile == "gelsight_mini"  # unresolved


def test_overlays_may_fix_what_they_then_validate():
    # the base is only validated with the overlays on: a period with a profile is invalid, unless reset
    s = load_scenario("drawer", overlays=["sensor.period=0.02", "sensor.profile=gelsight_mini",
                                          "sensor.period=0.01"])
    assert s.sensor.period == 0.01


# --- errors name the file and the field or overlay ---------------------------------------------


def test_a_bad_overlay_path_names_the_path_and_the_file():
    for item in ("grasp.forc=12", ("grasp.forc", 12.0), {"grasp.forc": 12.0}):
        with pytest.raises(OverlayError, match=r"drawer.yaml: .*unknown field 'grasp.forc' \(known: force"):
            load_scenario("drawer", overlays=[item])
    assert issubclass(OverlayError, ScenarioError) and issubclass(ScenarioError, ValueError)
    with pytest.raises(OverlayError, match=r"prismatic_7: cell gripper.gel.muu=1: unknown field 'gripper"):
        load_scenario("prismatic_7", overlays=[{"gel.muu": 1}])
    with pytest.raises(OverlayError, match="'grasp.force' is a float field, it has no field 'x'"):
        load_scenario("drawer", overlays=["grasp.force.x=1"])
    with pytest.raises(OverlayError, match="overlay 3: expected 'PATH=VALUE'"):
        load_scenario("drawer", overlays=[3])


def test_a_bad_overlay_value_names_the_overlay():
    with pytest.raises(OverlayError, match=r"drawer.yaml: --set grasp.force=strong: .*could not convert"):
        load_scenario("drawer", overlays=["grasp.force=strong"])
    with pytest.raises(OverlayError, match="--set grasp.force=12,16: one value per overlay, got 2"):
        load_scenario("drawer", overlays=["grasp.force=12,16"])
    with pytest.raises(OverlayError, match=r"drawer.yaml: --set gel.mu=-1: gripper"):
        load_scenario("drawer", overlays=[{"grasp.force": 12.0}, "gel.mu=-1"])
    with pytest.raises(OverlayError, match=r"^cell perturb.direction_deg=95: perturb.direction_deg must be"):
        load_scenario(defaults=Scenario(), overlays=[("perturb.direction_deg", 95.0)])
    assert load_scenario("drawer", overlays=["gel.mu=-1"], validate=False).gel.mu == -1.0


def test_file_and_text_errors_name_the_file_and_the_field(tmp_path):
    with pytest.raises(ScenarioError, match=r"^<text>: malformed YAML"):
        load_scenario(data="object: {kind: [drawer\n")
    with pytest.raises(ScenarioError, match=r"^<text>: unknown field 'object.handle.muu'"):
        load_scenario("drawer", data="object: {handle: {muu: 1}}")
    path = tmp_path / "bad.yaml"
    path.write_text("grasp: {force: strong}\n")
    with pytest.raises(ScenarioError, match=rf"^{path}: grasp.force: expected a number, got 'strong'"):
        load_scenario(path, overlays=["gel.mu=0.6"])
    path.write_text("gripper: {gel: {mu: -1}}\n")
    with pytest.raises(ScenarioError, match=rf"^{path}: gripper.gel.mu") as info:
        load_scenario(path, overlays=["grasp.force=12"])  # the file's error, not the overlay's
    assert not isinstance(info.value, OverlayError)
    with pytest.raises(ScenarioError, match="unknown scenario 'no_such'; built-ins: .*drawer"):
        load_scenario("no_such")
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load_scenario(tmp_path / "missing.yaml")


# --- resolve once ----------------------------------------------------------------------------


def _spy(monkeypatch):
    """Counts apply_perturbations calls that made a new scenario (a deep copy) and every
    Scenario.validate call."""
    counts = {"applied": 0, "validated": 0}
    apply, validate = perturb.apply_perturbations, Scenario.validate

    def counting_apply(scenario):
        out = apply(scenario)
        counts["applied"] += out[0] is not scenario
        return out

    def counting_validate(self):
        counts["validated"] += 1
        return validate(self)

    monkeypatch.setattr(perturb, "apply_perturbations", counting_apply)
    monkeypatch.setattr(Scenario, "validate", counting_validate)
    return counts


def test_resolve_scenario_validates_and_applies_once_and_a_resolved_one_is_itself(monkeypatch):
    s = load_scenario("drawer", overlays=["perturb.direction_deg=20", "sensor.profile=gelsight_mini"])
    assert not is_resolved(s)
    counts = _spy(monkeypatch)
    r, draws = resolve_scenario(s)
    assert counts == {"applied": 1, "validated": 2} and is_resolved(r) and not is_resolved(s)
    assert set(draws) >= {"requested", "direction_G", "sensor_profile"} and r.sensor.profile == "ideal"
    assert resolve_scenario(r) == (r, {}) and resolve_scenario(r)[0] is r
    assert counts == {"applied": 1, "validated": 2}  # the fast path: no copy, no validation
    plain = load_scenario("drawer")
    assert resolve_scenario(plain)[0] is plain and is_resolved(plain)
    # a copy, or a perturbation set again, is resolved again (its perturbations are cleared)
    import dataclasses

    copy_of_r = dataclasses.replace(r)
    assert not is_resolved(copy_of_r) and scenario_hash(resolve_scenario(copy_of_r)[0]) == scenario_hash(r)
    r.perturb.direction_deg = 10.0
    assert not is_resolved(r)


def test_resolve_scenario_raises_naming_the_field():
    s = load_scenario("drawer", validate=False, overlays=["grasp.force=-1"])
    with pytest.raises(ValueError, match="grasp.force must be in"):
        resolve_scenario(s)


def test_the_station_takes_a_resolved_scenario_as_it_is_and_resolves_any_other(monkeypatch):
    from tacman_drake.station import MakeTacManStation

    s = load_scenario("drawer", overlays=["perturb.direction_deg=20"])
    r, _ = resolve_scenario(s)
    counts = _spy(monkeypatch)
    MakeTacManStation(r)
    assert counts == {"applied": 0, "validated": 0}
    MakeTacManStation(s)  # a user script's unresolved scenario: resolved here
    assert counts == {"applied": 1, "validated": 2}


@pytest.mark.parametrize("method", ["tacman", "servo"])
def test_run_episode_resolves_once(monkeypatch, method):
    from tacman_drake.evaluation import run_episode

    s = load_scenario("drawer", overlays=["perturb.direction_deg=20", "perturb.noise_mm=0.05"])
    expected = scenario_hash(resolve_scenario(s)[0])
    counts = _spy(monkeypatch)
    record = run_episode(s, method, simulation_time=0.02)
    assert counts["applied"] == 1  # one draw of the perturbations, for station, method and record
    # the episode validates its scenario once; a method's own station scenario (servo) once more
    assert counts["validated"] == (2 if method == "tacman" else 3)
    assert record["scenario_hash"] == expected and record["perturbation"]["requested"] == {
        "direction_deg": 20.0, "noise_mm": 0.05}


def test_the_entry_points_delegate_to_load_scenario():
    from tacman_drake import overlay, scenario
    from tacman_drake.batch import sweep

    assert not hasattr(scenario, "load_scenario_yaml")
    assert not hasattr(overlay, "cell_scenario") and not hasattr(overlay, "apply")
    base = load_scenario("drawer")
    assert scenario_hash(sweep.cell_scenario(base, {"gel.mu": 0.6})) == scenario_hash(
        load_scenario("drawer", overlays=["gel.mu=0.6"]))
