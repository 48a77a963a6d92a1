"""The docs point at code that exists: every `path.py:name` on the architecture page (the
frame's path through the files) is a module with that function, class or method; every page
the README links is there."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REF = re.compile(r"`((?:[\w]+/)+[\w]+\.py):([\w.]+)`")


def _defined(path: Path) -> set[str]:
    """Qualified names defined in a module: functions, classes, methods, module constants."""
    names: set[str] = set()

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names.add(prefix + child.name)
                walk(child, prefix + child.name + ".")
            elif isinstance(child, ast.Assign) and not prefix:
                names.update(t.id for t in child.targets if isinstance(t, ast.Name))

    walk(ast.parse(path.read_text(encoding="utf-8")), "")
    return names


REFS = sorted(set(REF.findall((ROOT / "docs" / "architecture.md").read_text(encoding="utf-8"))))


def test_the_architecture_page_traces_a_frame_through_real_code():
    assert len(REFS) >= 25  # the frame's path, step by step


@pytest.mark.parametrize(("module", "name"), REFS)
def test_each_reference_names_a_definition(module, name):
    path = ROOT / module
    assert path.is_file(), module
    assert name in _defined(path), f"{module} defines no {name}"


def test_every_page_the_readme_links_exists():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    links = re.findall(r"\]\(((?:docs|bench)/[^)#]+)\)", readme)
    assert links, "the README links its docs"
    missing = [link for link in links if not (ROOT / link).exists()]
    assert missing == []
