"""``hil calibrate --c-header FILE`` writes the calibration as a C initialiser that compiles
under the firmware gates and holds, field for field, what the Python core uses."""

import subprocess
import sys

import pytest
from c_helpers import C_DIR, calibrations, needs_c, tool

from ecu import ccore
from ecu.calibration import Calibration

sys.path.insert(0, str(C_DIR))
from build_ffi import FIRMWARE_FLAGS  # noqa: E402

pytestmark = needs_c

DUMP_C = """#include <stdio.h>
#include "cal.h"
int main(void) { fwrite(&ECU_CAL, sizeof ECU_CAL, 1, stdout); return 0; }
"""


@pytest.mark.parametrize("name", ["paper-10ms", "feedforward-10ms", "feedforward-5ms"])
def test_the_header_holds_the_calibration_field_for_field(tmp_path, name):
    gcc = tool("gcc")
    if gcc is None:
        pytest.skip("gcc not found")
    cal = calibrations()[name]
    (tmp_path / "cal.json").write_text(cal.to_json())
    done = subprocess.run([sys.executable, "-m", "hil", "calibrate", "--calibration",
                           str(tmp_path / "cal.json"), "--c-header", str(tmp_path / "cal.h")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    header = (tmp_path / "cal.h").read_text()
    assert "/* 0.1 N m s/rad */" in header and ".gears = {" in header
    (tmp_path / "dump.c").write_text(DUMP_C)
    exe = tmp_path / "dump"
    subprocess.run([gcc, *FIRMWARE_FLAGS, "-Werror", "-I", str(C_DIR), "-I", str(tmp_path),
                    str(tmp_path / "dump.c"), "-o", str(exe)], check=True, capture_output=True)
    raw = subprocess.run([str(exe)], capture_output=True, check=True).stdout
    m = ccore.load()
    written = m.ffi.from_buffer("ecu_cal_t *", raw)
    expected = ccore.c_calibration(cal, m)
    for field, _ in m.ffi.typeof("ecu_cal_t").fields:
        if field == "gears":
            for i in range(len(cal.gears)):
                for gf, _ in m.ffi.typeof("ecu_gear_cal_t").fields:
                    assert getattr(written.gears[i], gf) == getattr(expected.gears[i], gf)
        else:
            assert getattr(written, field) == getattr(expected, field), field
    assert Calibration.from_json(cal.to_json()) == cal


def test_a_bad_calibration_file_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    done = subprocess.run([sys.executable, "-m", "hil", "calibrate", "--calibration", str(bad),
                           "--c-header", str(tmp_path / "x.h")], capture_output=True, text=True)
    assert done.returncode == 2 and not (tmp_path / "x.h").exists()
    assert done.stderr.strip() == f"hil: error: --calibration {bad}: calibration: not valid " \
        "JSON (Expecting property name enclosed in double quotes: line 1 column 2 (char 1))"
