"""``pip install .`` builds the C core into the installed package (under CI, where the
project is installed from a clean clone, its absence fails the run)."""

import os
import sysconfig
from pathlib import Path

import pytest

from ecu import ccore


def test_pip_install_built_the_c_core_into_the_package():
    site = Path(sysconfig.get_paths()["platlib"])
    installed = site / "ecu"
    if not (installed / "core.py").is_file():  # an editable install, or none
        if os.environ.get("CI") == "true":
            pytest.fail(f"the project is not installed into {site} (make test installs it)")
        pytest.skip(f"the project is not installed (non-editable) into {site}")
    built = sorted(p.name for p in installed.glob("_ecu_c*.so"))
    assert len(built) == 1, f"no C core in {installed}: {ccore.unavailable_reason()}"


def test_the_checkout_imports_a_working_c_core_or_says_why():
    if ccore.available():
        assert ccore.unavailable_reason() == ""
    else:
        assert "reinstall with a C compiler" in ccore.unavailable_reason()
        if os.environ.get("CI") == "true":
            pytest.fail(ccore.unavailable_reason())
