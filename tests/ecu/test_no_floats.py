"""The ECU core is integer-only: its source has no float literal, no true division, no float()
call and no math import. Fails the moment someone adds ``0.5`` to the step."""

import ast
import inspect

import pytest

import ecu.controller
import ecu.core
import ecu.fixed
import ecu.modes
import ecu.signals
import ecu.state

CORE_MODULES = [ecu.core, ecu.fixed, ecu.modes, ecu.signals, ecu.controller, ecu.state]


def offences(tree: ast.AST) -> list[str]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, float | complex):
            found.append(f"float literal {node.value!r} at line {node.lineno}")
        elif isinstance(node, ast.BinOp | ast.AugAssign) and isinstance(node.op, ast.Div):
            found.append(f"true division at line {node.lineno}")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                node.func.id in ("float", "round", "divmod"):
            found.append(f"{node.func.id}() at line {node.lineno}")
        elif isinstance(node, ast.Import | ast.ImportFrom):
            names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
            if any(n.split(".")[0] in ("math", "numpy", "fractions", "decimal") for n in names):
                found.append(f"numeric import at line {node.lineno}")
    return found


@pytest.mark.parametrize("module", CORE_MODULES, ids=lambda m: m.__name__)
def test_core_module_is_integer_only(module):
    assert offences(ast.parse(inspect.getsource(module))) == []


def test_the_check_catches_a_float_in_the_step():
    bad = "def step(x):\n    return x * 0.5\n"
    assert offences(ast.parse(bad)) == ["float literal 0.5 at line 2"]
    assert offences(ast.parse("y = a / b\n")) == ["true division at line 1"]
