"""A node process (``python -m ecu``, ``python -m plant``) never loads asammdf, even where the
mdf extra installed it (python-can would import it on ``import can``: 0.5 s per process);
anywhere else, importing the nodes' entry points leaves it alone."""

import subprocess
import sys

import pytest

pytest.importorskip("asammdf", reason="the mdf extra (in the test extra) is missing")


def _imported(*args: str) -> set[str]:
    done = subprocess.run([sys.executable, "-X", "importtime", *args], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return {line.rpartition("|")[2].strip() for line in done.stderr.splitlines()
            if line.startswith("import time:")}


@pytest.mark.parametrize("node", ["ecu", "plant"])
def test_a_node_process_runs_without_loading_asammdf(node):
    modules = _imported("-m", node, "--help")
    assert "can" in modules and "can.io.mf4" in modules  # python-can as usual
    assert not [m for m in modules if m.startswith("asammdf.")]  # only the refused attempt


def test_the_harness_and_a_library_import_of_a_node_keep_asammdf():
    assert "asammdf.mdf" in _imported("-c", "import hil.cli")
    assert "asammdf.mdf" in _imported("-c", "import ecu.__main__, plant.__main__, can")
