"""Loading the repository's scripts (analysis/, diagrams/, tests/) in tests by file path."""

import importlib.util
from pathlib import Path


def load_script(path, name=None):
    """A script (analysis/, diagrams/, tests/) as a module, without putting its folder on sys.path."""
    path = Path(path)
    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
