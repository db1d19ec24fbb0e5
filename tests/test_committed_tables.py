"""Every table under docs/results/ regenerates byte-identical from the committed records.

Each suite or study table names its records in its title (``from A.jsonl, B.jsonl``); this test
reads them from docs/results/, rebuilds the table with the function that wrote it (the eval's own
writer, ``analysis/plot_suite.py``, ``analysis/plot_grasp_force.py``), and compares the text. Each
§IV experiment folder (docs/results/experiments/NAME/) holds its results.jsonl, results.json
(with the fields its script derived from the episode logs, which are not committed) and results.md;
the script that wrote them is rerun with ``--table_only`` on a copy of the records (nothing is
simulated; a case without a record fails). A table
edited by hand, or records changed without their table, fails here. Regenerate with the command
shown at the table on its page.

The pages show a committed table only by including its file (a MyST ```{include}``` of
docs/results/NAME.md): a page (or the README) holding a hand copy of any row of one fails here.
"""

import json
import re
import shlex
import shutil
from pathlib import Path

import pytest

from tacman_drake.batch import store
from tacman_drake.batch.suite import latest_records, robust_table_markdown, summarize, table_markdown

from scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
TABLES = sorted(RESULTS.glob("*.md"))
EXPERIMENTS = sorted(p.parent for p in (RESULTS / "experiments").glob("*/results.md"))


def _script(path):
    return load_script(path, f"committed_{path.stem}")


def _records(names):
    records = []
    for name in names:
        path = RESULTS / name
        assert path.is_file(), f"the table's records {name} are not committed in docs/results/"
        records += store.read_jsonl(path, who="test")
    return latest_records(records)


def _regenerate(text: str) -> str:
    title = text.splitlines()[0].removeprefix("### ")
    m = re.fullmatch(r"Suite `robust`: from (.+)", title)
    if m:  # analysis/plot_suite.py --robust
        return robust_table_markdown(_records(m.group(1).split(", ")), title=title)
    m = re.fullmatch(r"Evaluation suite: \d+ episodes from (.+)", title)
    if m:  # analysis/plot_suite.py
        return table_markdown(summarize(_records(m.group(1).split(", "))), title=title)
    m = re.fullmatch(r"Suite `(\w+)`(?:, [^`]*)?, from `(.+)`", title)
    if m:  # tacman-drake eval's own table
        name = m.group(2)
        if m.group(1) == "robust":
            return robust_table_markdown(_records([name]), title=title)
        return table_markdown(_records([name]), title=title)
    m = re.fullmatch(r"Grasping-force study: from (.+)", title)
    if m:  # analysis/plot_grasp_force.py
        pgf = _script(ROOT / "analysis" / "plot_grasp_force.py")
        return pgf.table(pgf.load([RESULTS / n for n in m.group(1).split(", ")]), title)
    m = re.fullmatch(r"FEM cross-check: from (.+)", title)
    if m:  # analysis/fem_table.py
        ft = _script(ROOT / "analysis" / "fem_table.py")
        return ft.table(*[ft.load_run(RESULTS / n) for n in m.group(1).split(", ")], title=title)
    m = re.match(r"δ0 slip test on the FEM pad: from (\S+\.jsonl) ", title)
    if m:  # diagrams/fem_slip_test.py
        fst = _script(ROOT / "diagrams" / "fem_slip_test.py")
        lines = (RESULTS / m.group(1)).read_text(encoding="utf-8").splitlines()
        return fst.markdown([json.loads(line) for line in lines if line.strip()], m.group(1))
    m = re.fullmatch(r"Partial slip of the layer marker field against Cattaneo–Mindlin: from (\S+\.json)",
                     title)
    if m:  # diagrams/layer_partial_slip.py
        lps = _script(ROOT / "diagrams" / "layer_partial_slip.py")
        data = json.loads((RESULTS / m.group(1)).read_text(encoding="utf-8"))
        return lps.table(data["runs"], data["command"], m.group(1))
    m = re.fullmatch(r"δ0 by pad model against the FEM pad: from (.+)", title)
    if m:  # analysis/delta0_models.py
        dm = _script(ROOT / "analysis" / "delta0_models.py")
        return dm.table(dm.load(*[RESULTS / n for n in m.group(1).split(", ")]), title)
    raise AssertionError(f"no generator known for a table titled {title!r}")


def test_there_are_tables_to_check():
    assert len(TABLES) >= 6
    assert {p.name for p in EXPERIMENTS} >= {"ambiguous_priors", "ambiguous_priors_centred",
                                            "imperfect_priors", "unknown_priors", "obsolescent_priors",
                                            "imperfect_grasp"}


@pytest.mark.parametrize("path", TABLES, ids=[p.name for p in TABLES])
def test_committed_table_regenerates_from_committed_records(path):
    text = path.read_text(encoding="utf-8")
    assert _regenerate(text) == text


def test_a_changed_record_changes_the_table(tmp_path):
    # the comparison can fail: one success turned into a failure changes the smoke table
    path = RESULTS / "eval_smoke_distributed.md"
    records = _records(["eval_smoke_distributed.jsonl"])
    title = path.read_text(encoding="utf-8").splitlines()[0].removeprefix("### ")
    records[0] = {**records[0], "success": False, "sr_w": 0.0}
    assert table_markdown(records, title=title) != path.read_text(encoding="utf-8")


@pytest.mark.parametrize("folder", EXPERIMENTS, ids=[p.name for p in EXPERIMENTS])
def test_committed_experiment_table_regenerates_from_its_records(folder, tmp_path, monkeypatch):
    text = (folder / "results.md").read_text(encoding="utf-8")
    command = re.search(r"^`python (diagrams/\w+\.py) (.*)`$", text, re.M)
    assert command, "results.md quotes the command that made it"
    argv = shlex.split(command.group(2))
    out = Path(argv[argv.index("--out") + 1])
    assert not out.is_absolute() and (ROOT / out).resolve() == folder.resolve()
    (tmp_path / out).mkdir(parents=True)
    # the logs are not committed: results.json keeps the fields that came from them
    for name in ("results.jsonl", "results.json"):
        shutil.copy(folder / name, tmp_path / out / name)
    monkeypatch.chdir(tmp_path)  # the quoted --out, relative, lands in the copy
    assert _script(ROOT / command.group(1)).main(argv + ["--table_only"]) == 0
    assert (tmp_path / out / "results.md").read_text(encoding="utf-8") == text


def test_table_only_names_the_cases_without_a_record(tmp_path, monkeypatch):
    from tacman_drake.batch.experiments import ExperimentError

    monkeypatch.chdir(tmp_path)
    script = _script(ROOT / "diagrams" / "unknown_priors.py")
    with pytest.raises(ExperimentError, match="no record of case"):
        script.main(["--out", "empty", "--table_only"])


SHOWN = ("eval_robust_stamped.md", "eval_robust.md", "fem.md", "eval_paper_limit3.md", "eval_paper_servo.md",
         "eval_paper.md")
"""Committed tables the documentation pages show in full, each through a MyST include of its file."""

PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
"""The README and the documentation pages (docs/*.md)."""

INCLUDE = re.compile(r"^```\{include\}[ \t]+(\S+)[ \t]*\n((?:[ \t]*:[\w-]+:.*\n)*)```[ \t]*$", re.M)
"""A MyST include: ```` ```{include} PATH ````, its ``:option: value`` lines, the closing fence."""


def _includes(page):
    """(the file an include on the page names, its options) for every include directive on it."""
    for m in INCLUDE.finditer(page.read_text(encoding="utf-8")):
        options = dict(re.findall(r"^[ \t]*:([\w-]+):[ \t]*(.*?)[ \t]*$", m.group(2), re.M))
        yield (page.parent / m.group(1)).resolve(), options


def _data_rows(text):
    """The rows of every Markdown table in the text but its header and separator rows."""
    rows, block = set(), []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append(line.rstrip())
        else:
            rows |= set(block[2:])
            block = []
    return rows


@pytest.mark.parametrize("name", SHOWN)
def test_a_page_shows_the_committed_table_by_including_it(name):
    target = (RESULTS / name).resolve()
    shown = [(page, options) for page in PAGES for path, options in _includes(page) if path == target]
    assert shown, f"no page includes docs/results/{name} (```{{include}} results/{name}```)"
    for page, options in shown:
        # the whole table: at most the title line and the blank line after it skipped, nothing cut off
        assert int(options.get("start-line", 0)) <= 2 and not {"end-line", "end-before", "start-after"} & set(
            options), f"{page.relative_to(ROOT)} includes only part of docs/results/{name}: {options}"


def test_every_included_table_is_a_committed_one():
    committed = {p.resolve() for p in TABLES} | {(f / "results.md").resolve() for f in EXPERIMENTS}
    included = [(page, path) for page in PAGES for path, _ in _includes(page)]
    assert included
    for page, path in included:
        assert path.is_file(), f"{page.relative_to(ROOT)} includes {path}, which does not exist"
        if RESULTS.resolve() in path.parents:
            assert path in committed, f"{page.relative_to(ROOT)} includes {path.name}, no committed table"


def test_no_page_pastes_a_committed_table():
    # a hand copy of any row (the header and separator rows aside) of any committed table fails
    tables = TABLES + [f / "results.md" for f in EXPERIMENTS]
    rows = {row: t for t in tables for row in _data_rows(t.read_text(encoding="utf-8"))}
    assert len(rows) > 100
    for page in PAGES:
        for line in page.read_text(encoding="utf-8").splitlines():
            table = rows.get(line.rstrip())
            assert table is None, (f"{page.relative_to(ROOT)} pastes a row of "
                                   f"{table.relative_to(ROOT)}; include the file instead: {line[:80]}")
