"""The layout's rules, checked: who may import whom (the DBC is the only contract between the
ECU and the plant), and every module and function small enough to read in one sitting."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("ecu", "plant", "dbc", "canlink", "hil")
#: a package -> the project packages it may import (besides itself)
ALLOWED = {
    "dbc": set(),  # the bus contract imports nothing else of ours
    "canlink": set(),  # the transport and runtime: no project knowledge
    "ecu": {"dbc", "canlink"},
    "plant": {"dbc", "canlink"},
    "hil": {"dbc", "canlink", "ecu", "plant"},
}
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60


def _modules():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield pkg, path, ast.parse(path.read_text(encoding="utf-8"))


def _imports(tree: ast.AST) -> set[str]:
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
    return found


MODULES = list(_modules())


@pytest.mark.parametrize("pkg", PACKAGES)
def test_each_package_imports_only_what_the_layout_allows(pkg):
    bad = {}
    for owner, path, tree in MODULES:
        if owner != pkg:
            continue
        ours = {name.split(".")[0] for name in _imports(tree)} & set(PACKAGES)
        extra = ours - ALLOWED[pkg] - {pkg}
        if extra:
            bad[str(path.relative_to(ROOT))] = sorted(extra)
    assert bad == {}


def test_analysis_reads_runs_and_never_runs_the_rig():
    for _, path, tree in MODULES:
        if "analysis" in path.parts:
            assert not any(m.startswith(("hil.rig", "hil.studies", "hil.cli"))
                           for m in _imports(tree)), path


def test_no_module_is_longer_than_a_sitting():
    long = {str(p.relative_to(ROOT)): n for _, p, _ in MODULES
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert long == {}


def test_no_function_is_longer_than_a_screen():
    long = {}
    for _, path, tree in MODULES:
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(ROOT)}:{node.name}"] = n
    assert long == {}
