"""What the shipped packages import is what `pip install .` installs: no runtime module may
need a test extra (python -m hil.studies.fuzz once needed hypothesis from it). A product
extra (``mdf``: asammdf) may be imported where its absence is handled and tested
(tests/hil/analysis/test_mdf.py)."""

import ast
import importlib.metadata
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ("ecu", "plant", "dbc", "canlink", "hil")


def _imported_top_levels() -> set[str]:
    names: set[str] = set()
    for pkg in SHIPPED:
        for path in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - set(SHIPPED) - {"__future__"}


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_every_third_party_import_is_a_runtime_dependency():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extras = [d for name, deps in project["optional-dependencies"].items()
              if name not in ("test", "dev") for d in deps]
    runtime = {_normalise(re.split(r"[<>=!~ \[;]", d, maxsplit=1)[0])
               for d in [*project["dependencies"], *extras]}
    dists = importlib.metadata.packages_distributions()
    missing = {}
    for module in sorted(_imported_top_levels()):
        owners = {_normalise(d) for d in dists.get(module, [module])}
        if not owners & runtime:
            missing[module] = sorted(owners)
    assert missing == {}, f"imported by the product, not in [project] dependencies: {missing}"


def test_the_test_only_references_stay_out_of_the_product():
    assert "crccheck" not in _imported_top_levels()


def test_every_package_folder_is_shipped():
    """pyproject lists the packages by hand: a new sub-package must be in the list, or
    `pip install .` would leave it out (the tests run against the installed project)."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
                 ["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for pkg in SHIPPED for p in (ROOT / pkg).rglob("*.py")}
    assert found <= listed, f"not in [tool.setuptools] packages: {sorted(found - listed)}"
