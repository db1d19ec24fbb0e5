"""The evaluation suite (tacman-drake eval): SR_W per category against hand-computed numbers,
enumeration and bad input, resume and error records with a fake runner, Ctrl-C, the lock, and
real episodes through the spawn process pool and through Ray giving the same records."""

import io
import json
import math

import pytest

from tacman_drake.batch import store, suite
from tacman_drake.cli import main
from tacman_drake.methods import method_names
from tacman_drake.batch.suite import SuiteError, episode_key, episodes, run_suite, summarize, table_markdown
from tacman_drake.catalog import load_scenario

METHODS = method_names()

FAKE_SUITE = {"smoke": ["prismatic_0", "prismatic_1", "revolute_0", "pb2_0", "pb2_1", "pb2_2"]}


def _fake_category(name):
    stem = name.split("_")[0]
    return {"prismatic": "prismatic", "revolute": "revolute", "pb2": "PB-2", "drawer": "prismatic",
            "cabinet": "revolute"}.get(stem, "other")


@pytest.fixture
def fake_library(monkeypatch):
    """Stands in for tacman_drake.library (suite names and categories)."""
    def names(s):
        if s not in FAKE_SUITE:
            raise KeyError(s)
        return list(FAKE_SUITE[s])

    monkeypatch.setattr(suite, "known_suites", lambda: ("paper", "smoke"))
    monkeypatch.setattr(suite, "suite_names", names)
    monkeypatch.setattr(suite, "category", _fake_category)


def fake_runner(spec):
    """A record shaped like run_episode's, decided by the name: *_0 succeeds, others reach 40 %."""
    ok = spec["scenario"].endswith("_0")
    return {"scenario": spec["scenario"], "method": spec["method"],
            "seed": 0 if spec["seed"] is None else spec["seed"], "success": ok, "sr_w": 1.0 if ok else 0.4,
            "progress": 0.25 if ok else 0.1, "target": 0.25, "joint_type": "prismatic", "sim_time_s": 3.0,
            "wall_time_s": 0.1, "rtf": 30.0, "time_to_success_s": 2.5 if ok else None,
            "termination": "success" if ok else "timeout", "cycles": None, "max_slip_mm": 0.0,
            "max_dN_mm": 0.0, "max_dS_mm": 0.0, "initial_contact": None, "time_step": 0.003}


class Counting:
    def __init__(self, fail_on=(), interrupt_after=None):
        self.calls, self.fail_on, self.interrupt_after = [], set(fail_on), interrupt_after

    def __call__(self, spec):
        if self.interrupt_after is not None and len(self.calls) == self.interrupt_after:
            raise KeyboardInterrupt
        self.calls.append((spec["scenario"], spec["method"]))
        if spec["scenario"] in self.fail_on:
            raise RuntimeError("solver blew up")
        return fake_runner(spec)


def _lines(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


# --- SR_W per category -----------------------------------------------------------------------

def test_summarize_against_hand_computed_numbers(tmp_path):
    def rec(name, method, cat, sr, tts=None, **extra):
        return {"key": episode_key(name, method), "scenario": name, "method": method, "category": cat,
                "sr_w": sr, "success": tts is not None, "time_to_success_s": tts, **extra}

    rows = [
        rec("p0", "tacman", "prismatic", 1.0, 10.0),
        rec("p1", "tacman", "prismatic", 1.0, 14.0),
        rec("p2", "tacman", "prismatic", 0.2),  # replaced below by its retry
        rec("p3", "tacman", "prismatic", None, termination="error", error="RuntimeError: boom"),
        rec("p0", "preplanned", "prismatic", 0.3),
        rec("p1", "preplanned", "prismatic", 0.6),
        rec("d0", "preplanned", "other", 0.5, joint_type="revolute"),  # a built-in door
        rec("b0", "impedance", "PB-3", 0.0),
        rec("p2", "tacman", "prismatic", 0.5),  # the retry of p2: the later line wins
    ]
    path = tmp_path / "eval.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"key": "cut sho')  # a partial line
    records = store.read_jsonl(path, warn=lambda m: None)
    assert len(records) == 9
    stats = summarize(records)
    assert list(stats) == [("prismatic", "tacman"), ("prismatic", "preplanned"), ("revolute", "preplanned"),
                           ("PB-3", "impedance")]
    s = stats[("prismatic", "tacman")]
    # SR_W over p0, p1, p2 (retry) = 1, 1, 0.5: mean 5/6, population std sqrt(1/18); p3 is an error
    assert (s.n, s.errors, s.successes, s.failures) == (3, 1, 2, 1)
    assert s.mean_sr_w == pytest.approx(5 / 6) and s.std_sr_w == pytest.approx(math.sqrt(1 / 18))
    assert s.success_rate == pytest.approx(2 / 3)
    assert s.mean_time_to_success_s == pytest.approx(12.0) and s.std_time_to_success_s == pytest.approx(2.0)
    assert s.times_to_success_s == (10.0, 14.0)
    assert s.sr_ws == (1.0, 1.0, 0.5)  # per object, first-seen order, the retry's value for p2
    s = stats[("prismatic", "preplanned")]
    assert s.mean_sr_w == pytest.approx(0.45) and s.std_sr_w == pytest.approx(0.15)
    assert s.success_rate == 0 and s.mean_time_to_success_s is None
    s = stats[("revolute", "preplanned")]  # "other" + joint_type revolute → revolute
    assert (s.n, s.mean_sr_w, s.std_sr_w) == (1, 0.5, 0.0)

    md = table_markdown(stats, title="t")
    lines = md.splitlines()
    assert lines[0] == "### t"
    assert "| method | prismatic | revolute | PB-3 |" in lines
    assert "| Tac-Man | 83.3 ± 23.6 (n=3), 1 error | — | — |" in lines
    assert "| pre-planned | 45.0 ± 15.0 (n=2) | 50.0 ± 0.0 (n=1) | — |" in lines
    assert "| impedance | — | — | 0.0 ± 0.0 (n=1) |" in lines
    assert ("| FlowBot3D | not run: needs PartNet-Mobility and trained weights, unavailable offline "
            "| — | — |") in lines
    assert "| prismatic | Tac-Man | 3 | 2/3 | 66.7 | 83.3 ± 23.6 | 12.0 ± 2.0 | 1 |" in lines
    assert "| prismatic | pre-planned | 2 | 0/2 | 0.0 | 45.0 ± 15.0 | — | 0 |" in lines
    assert "7 episodes with a result, 1 error (not counted in n)" in md
    assert table_markdown(records) == table_markdown(stats)  # records or stats alike


# --- enumeration and bad input ---------------------------------------------------------------

def test_episodes_enumeration(fake_library):
    specs = episodes("smoke", ["tacman", "preplanned"], seed=3, simulation_time=2.0)
    assert len(specs) == 12
    assert [(s["scenario"], s["method"]) for s in specs[:3]] == [
        ("prismatic_0", "tacman"), ("prismatic_0", "preplanned"), ("prismatic_1", "tacman")]
    s = specs[-1]
    assert (s["category"], s["suite"], s["seed"], s["simulation_time"]) == ("PB-2", "smoke", 3, 2.0)
    assert json.loads(s["key"]) == {"scenario": "pb2_2", "method": "preplanned", "seed": 3,
                                    "simulation_time": 2.0}  # no suite in the key
    names = [s["scenario"] for s in episodes("smoke", ["tacman"], limit=1)]
    assert names == ["prismatic_0", "revolute_0", "pb2_0"]  # the first of each category
    names = [s["scenario"] for s in episodes("smoke", ["tacman"], limit=2)]
    assert names == ["prismatic_0", "prismatic_1", "revolute_0", "pb2_0", "pb2_1"]
    names = [s["scenario"] for s in episodes("smoke", ["preplanned"], only="pb2_1,revolute_0")]
    assert names == ["revolute_0", "pb2_1"]  # suite order
    assert len(episodes("smoke")) == 6 * len(METHODS)  # default: every method


@pytest.mark.parametrize("kwargs, words", [
    ({"suite": "papr"}, ["unknown suite 'papr'", "paper, smoke"]),
    ({"methods": ["tacman", "tacmann"]}, ["unknown method 'tacmann'", "tacman, servo, preplanned"]),
    ({"methods": "tacman,tacman"}, ["'tacman' given twice"]),
    ({"methods": "tacman,"}, ["--methods", "comma-separated"]),
    ({"only": "prismatic_0,drawerr"}, ["--only", "'drawerr' is not in suite 'smoke'", "prismatic_0"]),
    ({"limit": 0}, ["--limit", "got 0"]),
    ({"seed": -1}, ["--seed", "got -1"]),
    ({"simulation_time": 0.0}, ["--simulation_time", "got 0.0"]),
    ({"simulation_time": float("nan")}, ["--simulation_time"]),
])
def test_bad_input_names_the_value(fake_library, kwargs, words):
    args = {"suite": "smoke", "methods": ["tacman"], **kwargs}
    with pytest.raises(SuiteError) as e:
        episodes(args.pop("suite"), args.pop("methods"), **args)
    for w in words:
        assert w in str(e.value)


def test_cli_bad_input_exits_2_and_touches_nothing(fake_library, tmp_path, capsys):
    out = tmp_path / "e.jsonl"
    cases = [
        (["--suite", "papr"], "unknown suite 'papr'"),
        (["--suite", "smoke", "--methods", "tacman,teleport"], "unknown method 'teleport'"),
        (["--suite", "smoke", "--only", "nope_3"], "'nope_3' is not in suite 'smoke'"),
        (["--suite", "smoke", "--backend", "dask"], "unknown backend 'dask'"),
        (["--suite", "smoke", "--workers", "0"], "--workers must be an integer >= 1, got 0"),
        (["--suite", "smoke", "--limit", "-2"], "--limit must be an integer >= 1, got -2"),
    ]
    for argv, words in cases:
        assert main(["eval", *argv, "--out", str(out)]) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("tacman-drake: error: ") and words in err, (argv, err)
    assert not out.exists()


def test_ray_missing_is_a_clear_error(fake_library, monkeypatch, tmp_path, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    out = tmp_path / "e.jsonl"
    assert main(["eval", "--suite", "smoke", "--methods", "tacman", "--backend", "ray",
                 "--out", str(out)]) == 2
    assert "pip install tacman-drake[ray]" in capsys.readouterr().err
    assert not out.exists()


def test_no_library_is_a_clear_error(monkeypatch, tmp_path, capsys):
    import sys

    import tacman_drake

    monkeypatch.setitem(sys.modules, "tacman_drake.library", None)  # `import` raises
    monkeypatch.delattr(tacman_drake, "library", raising=False)  # set by an earlier import
    out = tmp_path / "e.jsonl"
    assert main(["eval", "--suite", "paper", "--methods", "preplanned", "--limit", "1", "--workers", "1",
                 "--simulation_time", "0.1", "--quiet", "--out", str(out)]) == 2
    assert "evaluation suites need tacman_drake.library" in capsys.readouterr().err
    assert not out.exists()


def test_the_real_library_suites():
    """The interface of tacman_drake.library as this module uses it."""
    specs = episodes("paper", ["tacman"])
    cats = [s["category"] for s in specs]
    assert len(specs) == 150 and [cats.count(c) for c in suite.CATEGORIES] == [25] * 6
    assert [s["scenario"] for s in episodes("paper", ["tacman"], limit=1)] == [
        "prismatic_0", "revolute_0", "pb2_0", "pb3_0", "pb4_0", "pb5_0"]
    smoke = episodes("smoke", ["tacman"])
    assert {s["category"] for s in smoke} == set(suite.CATEGORIES)
    with pytest.raises(SuiteError, match="unknown suite 'papr'"):
        episodes("papr", ["tacman"])


# --- resume, error records, Ctrl-C, the lock (fake runner, in-process) ------------------------

def test_resume_skips_finished_episodes(fake_library, tmp_path):
    out = tmp_path / "e.jsonl"
    run = Counting()
    stream = io.StringIO()
    result = run_suite("smoke", ["tacman"], workers=1, out=out, runner=run, stream=stream)
    assert len(run.calls) == 6 and result.complete and result.successes == 3 and result.ran == 6
    text = stream.getvalue()
    assert "[1/6] prismatic prismatic_0/tacman: success sr_w=1.0 success at 2.5 s" in text
    assert "eval [" in text and "6/6" in text  # the progress bar
    lines = _lines(out)
    assert [(x["scenario"], x["category"], x["suite"]) for x in lines[:3]] == [
        ("prismatic_0", "prismatic", "smoke"), ("prismatic_1", "prismatic", "smoke"),
        ("revolute_0", "revolute", "smoke")]
    assert all(x["key"] == episode_key(x["scenario"], "tacman") for x in lines)
    assert result.stats[("PB-2", "tacman")].mean_sr_w == pytest.approx(0.6)  # 1, .4, .4
    # prismatic: 1, .4 → 70 ± 30 %; PB-2: 1, .4, .4 → 60 ± sqrt(.08) = 28.3 %
    assert "| Tac-Man | 70.0 ± 30.0 (n=2) | 100.0 ± 0.0 (n=1) | 60.0 ± 28.3 (n=3) |" in (
        tmp_path / "e.md").read_text()

    run = Counting()  # everything done: nothing runs
    result = run_suite("smoke", ["tacman"], workers=1, out=out, runner=run, progress=False)
    assert run.calls == [] and result.skipped == 6 and result.ran == 0 and result.complete

    # one line lost, the last cut short by an interrupted write: only those two rerun
    good = out.read_text().splitlines(keepends=True)
    out.write_text("".join(good[:3] + good[4:5]) + good[5][:20])
    run = Counting()
    result = run_suite("smoke", ["tacman"], workers=1, out=out, runner=run, progress=False,
                       stream=io.StringIO())
    assert sorted(run.calls) == [("pb2_0", "tacman"), ("pb2_2", "tacman")] and result.skipped == 4
    assert len(_lines(out)) == 6  # the partial line was removed, the file is clean JSONL

    # another method and another seed are other episodes; the same keys hold across suites
    run = Counting()
    run_suite("smoke", ["tacman", "preplanned"], workers=1, out=out, runner=run, progress=False, seed=1,
              only=["revolute_0"])
    assert run.calls == [("revolute_0", "tacman"), ("revolute_0", "preplanned")]


def test_exception_becomes_an_error_record_and_is_retried(fake_library, tmp_path):
    out = tmp_path / "e.jsonl"
    run = Counting(fail_on={"revolute_0"})
    result = run_suite("smoke", ["tacman", "preplanned"], workers=1, out=out, runner=run, progress=False)
    assert len(run.calls) == 12  # the run went on past the failures
    assert result.errors == 2 and not result.complete and result.successes == 4
    errs = [x for x in _lines(out) if "error" in x]
    assert [(e["scenario"], e["method"]) for e in errs] == [("revolute_0", "tacman"),
                                                            ("revolute_0", "preplanned")]
    e = errs[0]
    assert e["error"] == "RuntimeError: solver blew up" and e["termination"] == "error"
    assert e["success"] is False and e["category"] == "revolute" and e["suite"] == "smoke"
    assert e["key"] == episode_key("revolute_0", "tacman") and e["seed"] is None
    assert result.stats[("revolute", "tacman")].errors == 1 and result.stats[("revolute", "tacman")].n == 0
    assert "| Tac-Man | 70.0 ± 30.0 (n=2) | — (1 error) |" in (tmp_path / "e.md").read_text()

    run = Counting()  # only the two errored episodes run again; their new records win
    result = run_suite("smoke", ["tacman", "preplanned"], workers=1, out=out, runner=run, progress=False)
    assert run.calls == [("revolute_0", "tacman"), ("revolute_0", "preplanned")]
    assert result.complete and result.stats[("revolute", "tacman")].n == 1


def test_cli_exit_codes_with_a_fake_runner(fake_library, monkeypatch, tmp_path, capsys):
    out = tmp_path / "e.jsonl"
    monkeypatch.setattr(suite, "run_suite_episode", Counting(fail_on={"pb2_1"}))
    argv = ["eval", "--suite", "smoke", "--methods", "tacman", "--workers", "1", "--out", str(out),
            "--quiet"]
    assert main(argv) == 1  # an episode raised
    cap = capsys.readouterr()
    assert "1 errors (retried on rerun)" in cap.out and "| Tac-Man |" in cap.out and cap.err == ""
    monkeypatch.setattr(suite, "run_suite_episode", Counting())
    assert main(argv) == 0  # the retry succeeded: every episode has a result
    assert "eval smoke: 6 episodes (1 run now, 5 from" in capsys.readouterr().out
    monkeypatch.setattr(suite, "run_suite_episode", Counting(interrupt_after=0))
    assert main(argv + ["--seed", "4"]) == 130  # Ctrl-C
    assert "interrupted; 0 new episodes saved" in capsys.readouterr().err


def test_interrupt_keeps_finished_episodes(fake_library, tmp_path):
    out = tmp_path / "e.jsonl"
    with pytest.raises(KeyboardInterrupt):
        run_suite("smoke", ["tacman"], workers=1, out=out, runner=Counting(interrupt_after=2),
                  progress=False, stream=io.StringIO())
    assert [x["scenario"] for x in _lines(out)] == ["prismatic_0", "prismatic_1"]
    run = Counting()
    result = run_suite("smoke", ["tacman"], workers=1, out=out, runner=run, progress=False)
    assert len(run.calls) == 4 and result.skipped == 2 and result.complete


def test_a_second_run_on_the_same_file_is_refused(fake_library, tmp_path):
    out = tmp_path / "e.jsonl"
    with open(out, "ab") as fh:
        store.lock(fh, out, "test")
        with pytest.raises(SuiteError, match="another tacman-drake eval is writing this file"):
            run_suite("smoke", ["tacman"], workers=1, out=out, runner=Counting(), progress=False)


# --- real episodes: the spawn process pool and Ray give the same records ----------------------

REAL = ["drawer", "cabinet_left", "no_such_scenario"]  # the last raises ScenarioError in the worker
RUN_KEYS = ("scenario", "method", "seed", "success", "sr_w", "progress", "target", "joint_type", "sim_time_s",
            "wall_time_s", "rtf", "time_to_success_s", "termination", "cycles", "max_slip_mm", "max_dN_mm",
            "max_dS_mm", "initial_contact", "time_step")


@pytest.fixture
def real_library(monkeypatch):
    monkeypatch.setattr(suite, "known_suites", lambda: ("paper", "smoke"))
    monkeypatch.setattr(suite, "suite_names", lambda s: list(REAL))
    monkeypatch.setattr(suite, "category", lambda name: "other")  # joint_type decides for the built-ins


def _by_key(path):
    return {x["key"]: x for x in _lines(path)}


def test_process_and_ray_backends_run_real_episodes_alike(real_library, tmp_path, capsys):
    import ray  # noqa: F401  (declared in the test extra: pip install -e .[test])

    a, b = tmp_path / "process.jsonl", tmp_path / "ray.jsonl"
    rc = main(["eval", "--suite", "smoke", "--methods", "preplanned", "--simulation_time", "0.5",
               "--workers", "2", "--out", str(a), "--quiet"])
    assert rc == 1  # no_such_scenario's episode raised; the other two ran
    assert "eval smoke: 3 episodes (3 run now, 0 from" in capsys.readouterr().out
    result = run_suite("smoke", ["preplanned"], simulation_time=0.5, workers=2, out=b, backend="ray",
                       progress=False)
    assert result.ran == 3 and result.errors == 1
    assert result.ray_init_s is not None and result.ray_init_s > 0  # this run started (and stopped) Ray
    ra, rb = _by_key(a), _by_key(b)
    assert set(ra) == set(rb) == {episode_key(n, "preplanned", None, 0.5) for n in REAL}
    for key in ra:
        x, y = dict(ra[key]), dict(rb[key])
        if "error" not in x:
            assert set(RUN_KEYS) | {"category", "suite", "key"} <= set(x)
            assert x["wall_time_s"] > 0 and y["wall_time_s"] > 0
            for k in ("wall_time_s", "rtf"):
                x.pop(k), y.pop(k)
        assert x == y, key
    drawer = ra[episode_key("drawer", "preplanned", None, 0.5)]
    assert (drawer["category"], drawer["joint_type"], drawer["sim_time_s"]) == ("prismatic", "prismatic", 0.5)
    assert drawer["termination"] == "timeout" and drawer["success"] is False
    assert ra[episode_key("cabinet_left", "preplanned", None, 0.5)]["category"] == "revolute"
    err = ra[episode_key("no_such_scenario", "preplanned", None, 0.5)]
    assert err["error"].startswith("ScenarioError: unknown scenario 'no_such_scenario'")
    assert err["termination"] == "error" and err["category"] == "other"


# -- the robustness suite -----------------------------------------------------------------------

def test_robust_enumeration_rows_and_methods():
    specs = suite.episodes("robust")
    assert len(suite.suite_names("robust")) == 24
    n_rows, n_base = len(suite.ROBUST_ROWS), len(suite.ROBUST_BASELINE_ROWS)
    assert len(specs) == 24 * (2 * n_rows + 2 * n_base)
    assert {s["row"] for s in specs if s["method"] == "preplanned"} == set(suite.ROBUST_BASELINE_ROWS)
    assert len({s["key"] for s in specs}) == len(specs)
    few = suite.episodes("robust", ["servo"], limit=1, rows="push_5N,noise_2zeta")
    assert [(s["scenario"], s["row"]) for s in few[:2]] == [("prismatic_0", "noise_2zeta"),
                                                             ("prismatic_0", "push_5N")]
    assert len(few) == 12 and few[0]["perturb"] == {"noise_mm": 2 * suite.ZETA_MM}
    assert few[0]["overlay"] is None


def test_robust_filtered_rows_are_the_noise_rows_with_the_preprocessor():
    raw, filt = suite.episodes("robust", ["tacman"], only=["prismatic_0"],
                               rows="noise_2zeta,noise_2zeta_filtered")
    assert raw["perturb"] == filt["perturb"] == {"noise_mm": 2 * suite.ZETA_MM}
    assert raw["overlay"] is None and filt["overlay"] == {"preprocess.enabled": True}
    assert raw["key"] != filt["key"]
    assert load_scenario("prismatic_0", overlays=[filt["overlay"]]).preprocess.enabled
    # --set is laid over the row's own fields
    (both,) = suite.episodes("robust", ["tacman"], only=["prismatic_0"], rows="noise_2zeta_filtered",
                             overlay={"sensor.period": 0.02})
    assert both["overlay"] == {"preprocess.enabled": True, "sensor.period": 0.02}


@pytest.mark.parametrize("kwargs, words", [
    (dict(suite="robust", rows="bogus"), "unknown row 'bogus'"),
    (dict(suite="paper", rows="push_5N"), "--rows applies to --suite robust only"),
    (dict(suite="robust", perturb={"push_n": 5.0}), "exclude each other"),
    (dict(suite="paper", perturb={"push_n": -1.0}), "perturb.push_n"),
])
def test_robust_bad_input_is_named(kwargs, words):
    name = kwargs.pop("suite")
    with pytest.raises(SuiteError, match=words):
        suite.episodes(name, ["servo"], **kwargs)


def test_unperturbed_keys_are_unchanged_so_committed_results_resume():
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / "results" / "eval_paper_servo_54a3628.jsonl"
    first = json.loads(path.read_text().splitlines()[0])
    assert first["key"] == episode_key(first["scenario"], "servo")
    assert episode_key("drawer", "servo", perturb={"push_n": 5.0}) != episode_key("drawer", "servo")


def _row_record(scenario, method, row, sr_w, cat="prismatic"):
    ok = sr_w >= 1.0
    return {"scenario": scenario, "method": method, "row": row, "perturb": {"x": 1} if row else None,
            "category": cat, "sr_w": sr_w, "success": ok, "time_to_success_s": 3.0 if ok else None,
            "key": f"{scenario}/{method}/{row}"}


def test_robust_table_against_hand_computed_numbers():
    records = [
        _row_record("prismatic_0", "servo", "push_5N", 1.0),
        _row_record("prismatic_1", "servo", "push_5N", 0.5),
        _row_record("revolute_0", "servo", "push_5N", 1.0, cat="revolute"),
        _row_record("prismatic_0", "servo", None, 1.0),  # nominal: same object → kept
        _row_record("prismatic_7", "servo", None, 0.0),  # nominal, no perturbed twin → left out
    ]
    rows = suite.summarize_rows(records)
    assert list(rows) == [suite.NOMINAL_ROW, "push_5N"]
    cell = rows["push_5N"][("prismatic", "servo")]
    assert cell.mean_sr_w == pytest.approx(0.75) and cell.std_sr_w == pytest.approx(0.25)
    assert rows[suite.NOMINAL_ROW][("prismatic", "servo")].n == 1
    text = suite.robust_table_markdown(records)
    assert "| push_5N | Tac-Man servo | 75.0 ± 25.0 (2) | 100.0 ± 0.0 (1) | 2/3 | 0 |" in text
    assert "| nominal | Tac-Man servo | 100.0 ± 0.0 (1) | — | 1/1 | 0 |" in text


def test_plot_suite_robust_writes_the_heat_map_and_table(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    path = tmp_path / "r.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in [
        _row_record("prismatic_0", "servo", "push_5N", 1.0),
        _row_record("prismatic_0", "tacman", "push_5N", 0.2)]))
    script = Path(__file__).resolve().parents[1] / "analysis" / "plot_suite.py"
    out = subprocess.run([sys.executable, str(script), str(path), "--robust",
                          "--out", str(tmp_path / "r.png")],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "r.png").stat().st_size > 5000
    assert "20.0 ± 0.0 (1)" in (tmp_path / "r.md").read_text()
