"""``python ecu/c/build_ffi.py`` puts the built library in place as a new file: a process
that has the old one loaded keeps it (copying into the loaded file crashed such processes)."""

import os
import sys

from c_helpers import C_DIR

sys.path.insert(0, str(C_DIR))
from build_ffi import install  # noqa: E402


def test_a_rebuild_replaces_the_library_and_leaves_an_open_one_whole(tmp_path):
    target = tmp_path / "_ecu_c.so"
    target.write_bytes(b"old library")
    built = tmp_path / "build" / "_ecu_c.so"
    built.parent.mkdir()
    built.write_bytes(b"new library, longer")
    with target.open("rb") as loaded:  # what a running process has mapped
        before = os.fstat(loaded.fileno()).st_ino
        install(built, target)
        assert loaded.read() == b"old library"
    assert target.read_bytes() == b"new library, longer"
    assert target.stat().st_ino != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["_ecu_c.so", "build"]
