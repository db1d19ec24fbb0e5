"""Sphinx configuration: the pages under docs/ (Markdown, MyST) and an API reference from the
docstrings (autodoc). ``make docs`` builds it into build/docs with warnings as errors."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the package as checked out (an editable install finds it too)
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))

project = "tacman_drake"
author = "tacman_drake developers"
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "pydrake_system_block"]
napoleon_google_docstring = True  # the dataclasses' "Attributes:" blocks
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # "Attributes:" as fields of the class, not a second description of each
napoleon_custom_sections = [("Curve", "Attributes"), ("Groove and board", "Attributes"),
                            ("Train", "Attributes"), ("Pin and wall contact", "Attributes"),
                            ("Handle", "Attributes")]
# (PlayboardParams groups its fields under these headings)
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "results/experiments/*/results.md", "results/*.md", "scenarios", "figures"]
myst_heading_anchors = 4  # `page.md#a-heading` links, as GitHub renders them
myst_enable_extensions = ["colon_fence"]
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the signatures carry them; the docstrings say the units
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
html_theme = "alabaster"
html_static_path = []
# Links from the pages to source files (``../tacman_drake/x.py``) are for readers on GitHub; Sphinx
# has no page for them. tests/test_readme.py checks every such link resolves.
suppress_warnings = ["myst.xref_missing"]


def _escape_bars(app, what, name, obj, options, lines):
    """The docstrings write magnitudes as |ΔN| (plain text); reST would read |…| as a substitution."""
    for i, line in enumerate(lines):
        row = line.strip()
        if "|" in line and not row.startswith("+") and not (row.startswith("|") and row.endswith("|")
                                                            and row.count("|") > 2):  # not a grid table
            lines[i] = line.replace("|", "\\|")


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
