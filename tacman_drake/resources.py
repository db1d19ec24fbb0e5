"""The package's models, found through Drake's ``PackageMap`` as ``package://tacman_drake/...``.

The models live at the top of the source tree (``models/``, with a ``package.xml``); the wheel
installs them inside the package (``tacman_drake/models``, pyproject.toml's package-dir). Either
place is the one package ``tacman_drake``: the installed package's folder first, then the source
checkout's (a checkout on ``sys.path`` or an editable install). A user's own SDFormat can include
them::

    parser = Parser(plant)
    add_package(parser)
    parser.AddModelsFromString('''<sdf version="1.9"><model name="my_arm"><include>
        <uri>package://tacman_drake/gen3/gen3.sdf</uri></include></model></sdf>''', "sdf")
"""

from pathlib import Path

PACKAGE = "tacman_drake"
_HERE = Path(__file__).resolve().parent
#: Where the models may be, in order: inside the installed package (a wheel), the source checkout.
MODELS_CANDIDATES = (_HERE / "models", _HERE.parent / "models")


def _is_ours(folder: Path) -> bool:
    """``folder`` holds this package's ``package.xml`` (not some other project's ``models/``)."""
    xml = folder / "package.xml"
    return xml.is_file() and f"<name>{PACKAGE}</name>" in xml.read_text(encoding="utf-8")


#: The models' folder: the first candidate that holds them (the installed package's if neither does,
#: and then ``add_package`` and ``model_path`` raise).
MODELS_DIR = next((c for c in MODELS_CANDIDATES if _is_ours(c)), MODELS_CANDIDATES[0])
PACKAGE_XML = MODELS_DIR / "package.xml"
GEN3_URL = f"package://{PACKAGE}/gen3/gen3.sdf"


def _require_models() -> None:
    if not _is_ours(MODELS_DIR):
        raise FileNotFoundError(
            f"tacman_drake's models (models/package.xml) are in neither {MODELS_CANDIDATES[0]} (an installed "
            f"package) nor {MODELS_CANDIDATES[1]} (a source checkout): a broken install")


def add_package(parser_or_map) -> None:
    """Registers ``package://tacman_drake`` with a ``Parser`` (its package map) or a
    ``PackageMap``; a second call is harmless."""
    package_map = parser_or_map.package_map() if hasattr(parser_or_map, "package_map") else parser_or_map
    _require_models()
    if package_map.Contains(PACKAGE):
        return
    package_map.AddPackageXml(str(PACKAGE_XML))


def model_path(relative: str) -> Path:
    """The file of ``package://tacman_drake/<relative>`` on disk."""
    _require_models()
    path = MODELS_DIR / relative
    if not path.exists():
        raise FileNotFoundError(f"no model {relative!r} in {MODELS_DIR}")
    return path
