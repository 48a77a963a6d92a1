"""``hil plant ...`` / ``hil ecu ...``: the nodes, exactly as ``python -m plant`` and
``python -m ecu`` (they parse their own options)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

NODES = ("plant", "ecu")


def run(node: str, argv: Sequence[str]) -> int:
    if node == "plant":
        from plant.__main__ import main as node_main
    else:
        from ecu.__main__ import main as node_main
    return int(node_main(list(argv)))


def add_parser(sub: Any) -> None:
    """Listed in ``hil --help`` only: :func:`hil.cli.main` hands their arguments on before
    parsing."""
    for node in NODES:
        sub.add_parser(node, help=f"run the {node} node (python -m {node} --help)",
                       add_help=False)
