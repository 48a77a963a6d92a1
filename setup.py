"""Builds the C twin of the ECU core (``ecu._ecu_c``, cffi API mode) with the package. The
extension is optional: without a C compiler ``pip install .`` still installs the Python core,
and ``ecu.ccore`` says why the C core is missing."""

import sys
from pathlib import Path

from setuptools import setup

sys.path.insert(0, str(Path(__file__).parent / "ecu" / "c"))
from build_ffi import builder  # noqa: E402

extension = builder().distutils_extension(tmpdir="build/cffi", verbose=False)
extension.optional = True
setup(ext_modules=[extension])
