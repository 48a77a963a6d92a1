"""The cffi (API mode) build of the C core as ``ecu._ecu_c``: the header's declarations, the
core's source compiled with the firmware flags. ``setup.py`` builds it with ``pip install``;
``python ecu/c/build_ffi.py`` builds it in place (a checkout's tests import it from there)."""

from __future__ import annotations

import re
from pathlib import Path

import cffi

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
HEADER = HERE / "ecu_core.h"
SOURCE = HERE / "ecu_core.c"
#: the C core's compiler gates (tests/ecu/c compiles it alone with them and -Werror; the
#: extension's cffi glue is Python C-API code, built with the interpreter's own flags)
FIRMWARE_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion",
                  "-Wshadow", "-pedantic",
                  # freestanding: gcc must not turn the histories' shift loop into memmove
                  "-ffreestanding", "-fno-tree-loop-distribute-patterns"]


def declarations(header: str) -> str:
    """The header without its preprocessor guards and includes (what cffi's cdef reads)."""
    lines = [ln for ln in header.splitlines()
             if not re.match(r"\s*#\s*(include|ifndef|endif|define\s+ECU_CORE_H)", ln)]
    return "\n".join(lines)


def builder(relative: bool = True) -> cffi.FFI:
    """The FFI builder; ``relative``: paths from the project root (what setuptools wants),
    else absolute (cffi's own ``compile`` runs the compiler in its build folder)."""
    ffi = cffi.FFI()
    ffi.cdef(declarations(HEADER.read_text(encoding="utf-8")))

    def path(p: Path) -> str:
        return str(p.relative_to(ROOT)) if relative else str(p)

    ffi.set_source("ecu._ecu_c", '#include "ecu_core.h"', sources=[path(SOURCE)],
                   include_dirs=[path(HERE)])
    return ffi


def install(built: Path, target: Path) -> None:
    """Copy ``built`` to ``target`` as a new file renamed over the old one: a process that
    has the old library loaded keeps its mapping (copying into it crashed such processes)."""
    import os
    import shutil

    part = target.with_name(target.name + ".part")
    shutil.copy2(built, part)
    os.replace(part, target)


if __name__ == "__main__":  # an in-place build: ecu/_ecu_c*.so next to the sources
    built = Path(builder(relative=False).compile(tmpdir=str(ROOT / "build" / "cffi")))
    install(built, ROOT / "ecu" / built.name)
    print(f"built {ROOT / 'ecu' / built.name}")
