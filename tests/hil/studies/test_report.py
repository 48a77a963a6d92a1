"""`hil report` writes the docs' measured pages from fresh runs: each says by what command,
when and on which machine, and its tables hold what the runs measured."""

import re

from hil.analysis.kpi import trace_kpis
from hil.params import scenario_with
from hil.rig import run
from hil.spec import RunSpec
from hil.studies.report import write_report


def test_pages_carry_their_command_date_and_machine(tmp_path):
    (plant,) = write_report(tmp_path, ["plant.md"])
    text = plant.read_text()
    assert re.search(r"Written by `hil report` on \d{4}-\d\d-\d\d \d\d:\d\d UTC; machine: "
                     r"\S+ .*CPUs, Python 3\.", text)


def test_the_plant_page_holds_the_open_loop_runs_it_made(tmp_path):
    (plant,) = write_report(tmp_path, ["plant.md"])
    rows = [line for line in plant.read_text().splitlines() if re.match(r"\| [123] \|", line)]
    assert len(rows) == 3
    k = trace_kpis(run(RunSpec(scenario_with("tip-in", {"gear": 2}), None, mode="mil")).trace)
    assert rows[1].split("|")[2].strip() == f"{k['overshoot_pct']:.3g}"


def test_the_bus_page_lists_every_frame_and_a_measured_log(tmp_path):
    (bus,) = write_report(tmp_path, ["bus.md"])
    text = bus.read_text()
    assert "| 0x100 | CLUTCH_REQ |" in text and "24-bit MAC" in text
    assert re.search(r"bus load \d+\.\d %", text)
    assert "| EMS_1 | " in text  # the decoded log's statistics
