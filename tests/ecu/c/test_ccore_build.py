"""``pip install .`` builds the C core into the installed package (under CI, where the
project is installed from a clean clone, its absence fails the run)."""

import importlib.metadata
import os

import pytest

from ecu import ccore


def test_pip_install_built_the_c_core_into_the_package():
    files = importlib.metadata.files("antishuffle-hil") or []
    built = [str(f) for f in files if f.name.startswith("_ecu_c") and f.suffix in (".so",
                                                                                   ".pyd")]
    editable = any("__editable__" in str(f) for f in files)
    if not built and (editable or os.environ.get("CI") != "true"):
        pytest.skip("an editable install (or no CI): the built extension is not listed")
    assert built == ["ecu/" + built[0].split("/")[-1]]


def test_the_checkout_imports_a_working_c_core_or_says_why():
    if ccore.available():
        assert ccore.unavailable_reason() == ""
    else:
        assert "reinstall with a C compiler" in ccore.unavailable_reason()
        if os.environ.get("CI") == "true":
            pytest.fail(ccore.unavailable_reason())
