"""`tacman-drake eval --suite smoke` in CI: every category × every method builds, grasps and runs.

Two simulated seconds per episode: enough for the grasp to settle (0.6 s) and the methods to
start moving, so the checks are about the world being right for each of them — the grasp closes
on every kind of handle (≥ 20 of a pad's 49 markers touch it — 35 on the default 15 mm bar —
and ΔN between 0.5 mm and α·e_n), nothing raises,
nothing is lost — not about task success (tests/test_closed_loop.py and the full suite do that).
"""

import json

import pytest

from tacman_drake.batch import suite
from tacman_drake import library

METHODS = ("tacman", "preplanned", "impedance")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "smoke.jsonl"
    result = suite.run_suite("smoke", list(METHODS), workers=2, out=out, simulation_time=2.0,
                             progress=False)
    records = [json.loads(line) for line in out.read_text().splitlines()]
    return result, records


def test_every_episode_has_a_record(smoke):
    result, records = smoke
    assert result.complete and result.errors == 0
    names = library.suite_names("smoke")
    assert len(records) == len(names) * len(METHODS)
    assert {(r["scenario"], r["method"]) for r in records} == {
        (n, m) for n in names for m in METHODS}
    assert {r["category"] for r in records} == set(library.CATEGORIES)


def test_the_grasp_closes_on_every_handle(smoke):
    _, records = smoke
    for r in records:
        c = r["initial_contact"]
        assert c is not None, r["scenario"]
        assert c["n_markers_left"] >= 20 and c["n_markers_right"] >= 20, (r["scenario"], c)
        assert 0.5 < c["dN_max_mm"] < 1.2, (r["scenario"], c)  # below α·e_n = 1.2 mm


def test_nothing_faults_and_tacman_holds_the_handle(smoke):
    _, records = smoke
    for r in records:
        assert r["termination"] not in ("error", "contact_lost", "fault_markers",
                                        "fault_calibration"), r
        if r["method"] == "tacman":  # the baselines may drag the handle (ξ: a 0.1 rad error)
            assert r["max_slip_mm"] < 1.0, r
