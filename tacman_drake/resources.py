"""The package's models, found through Drake's ``PackageMap`` as ``package://tacman_drake/...``.

The models live inside the package (``tacman_drake/models``, with a ``package.xml``), so an
installed wheel finds them as a source checkout does. A user's own SDFormat can include them::

    parser = Parser(plant)
    add_package(parser)
    parser.AddModelsFromString('''<sdf version="1.9"><model name="my_arm"><include>
        <uri>package://tacman_drake/gen3/gen3.sdf</uri></include></model></sdf>''', "sdf")
"""

from pathlib import Path

PACKAGE = "tacman_drake"
MODELS_DIR = Path(__file__).resolve().parent / "models"
PACKAGE_XML = MODELS_DIR / "package.xml"
GEN3_URL = f"package://{PACKAGE}/gen3/gen3.sdf"


def add_package(parser_or_map) -> None:
    """Registers ``package://tacman_drake`` with a ``Parser`` (its package map) or a
    ``PackageMap``; a second call is harmless."""
    package_map = parser_or_map.package_map() if hasattr(parser_or_map, "package_map") else parser_or_map
    if not PACKAGE_XML.exists():
        raise FileNotFoundError(f"tacman_drake's package.xml is missing ({PACKAGE_XML}): a broken install")
    if package_map.Contains(PACKAGE):
        return
    package_map.AddPackageXml(str(PACKAGE_XML))


def model_path(relative: str) -> Path:
    """The file of ``package://tacman_drake/<relative>`` on disk."""
    path = MODELS_DIR / relative
    if not path.exists():
        raise FileNotFoundError(f"no model {relative!r} in {MODELS_DIR}")
    return path
