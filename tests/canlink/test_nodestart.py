"""A node process (``python -m ecu``, ``python -m plant``) never loads asammdf, even where the
mdf extra installed it (python-can would import it on ``import can``: 0.5 s per process);
anywhere else, importing the nodes' entry points leaves it alone. A node whose starter is
already gone ends before its heavy imports (a SIGKILLed harness leaves nothing running)."""

import os
import subprocess
import sys

import pytest

from canlink.realtime import PARENT_PID_ENV


def _imported(*args: str, env: dict[str, str] | None = None, status: int = 0) -> set[str]:
    done = subprocess.run([sys.executable, "-X", "importtime", *args], capture_output=True,
                          text=True, timeout=60, env=env)
    assert done.returncode == status, done.stderr
    return {line.rpartition("|")[2].strip() for line in done.stderr.splitlines()
            if line.startswith("import time:")}


@pytest.mark.parametrize("node", ["ecu", "plant"])
def test_a_node_whose_starter_is_gone_ends_with_status_1_before_its_heavy_imports(node):
    gone = dict(os.environ, **{PARENT_PID_ENV: str(os.getpid() + 10**6)})  # not its parent
    modules = _imported("-m", node, "--help", env=gone, status=1)
    assert "canlink.nodestart" in modules
    assert not {"can", "numpy", "cantools"} & modules
    alive = dict(os.environ, **{PARENT_PID_ENV: str(os.getpid())})
    assert "can" in _imported("-m", node, "--help", env=alive)  # its starter is alive


@pytest.mark.parametrize("node", ["ecu", "plant"])
def test_a_node_process_runs_without_loading_asammdf(node):
    pytest.importorskip("asammdf", reason="the mdf extra (in the test extra) is missing")
    modules = _imported("-m", node, "--help")
    assert "can" in modules and "can.io.mf4" in modules  # python-can as usual
    assert not [m for m in modules if m.startswith("asammdf.")]  # only the refused attempt


def test_the_harness_and_a_library_import_of_a_node_keep_asammdf():
    pytest.importorskip("asammdf", reason="the mdf extra (in the test extra) is missing")
    assert "asammdf.mdf" in _imported("-c", "import hil.cli")
    assert "asammdf.mdf" in _imported("-c", "import ecu.__main__, plant.__main__, can")
