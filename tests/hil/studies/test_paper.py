"""``hil paper`` and ``hil sweep``: the report has every section with numbers, the paper's
claims hold in the shape we state, and the bus path gives the same numbers."""

import json
import subprocess
import sys

import pytest

from hil.studies.paper import write_paper

pytestmark = pytest.mark.slow  # worker processes

SECTIONS = ("## Design model", "## S0", "## Controlled scenarios", "## Table 3",
            "## Gain programmes", "## Sensitivity", "## Figures")
#: the gain programmes cut the slip area at least this much against constant K
GAIN_PROGRAMME_FACTOR = 2.0
#: clutch friction +-10 % keeps S1's overshoot below this (nominal 4.8 %, uncontrolled 57.5 %)
FRICTION_OVERSHOOT_BOUND = 15.0
#: a 0.1 s actuator lag keeps S1's overshoot below this: it is NOT the paper's "barely
#: changes" (measured 30.7 %), but still under the uncontrolled 57.5 %
LAG_OVERSHOOT_BOUND = 35.0


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return out, write_paper(out, jobs=2, progress=lambda *_: None)


def test_report_has_every_section_and_figure(paper):
    out, _ = paper
    text = (out / "README.md").read_text()
    for section in SECTIONS:
        assert section in text
    for fig in ("fig09_11_open_loop", "fig14_17_s1", "fig19_22_s2", "fig24_27_s3",
                "fig28_29_gains", "fig30_35_gain_programs", "fig36_37_actuator_lag",
                "fig38_39_friction"):
        assert (out / f"{fig}.png").stat().st_size > 10_000
        assert f"({fig}.png)" in text
        assert f'src="{fig}.png"' in (out / "index.html").read_text()  # the page shows it
    assert text.count("Verdict:") >= 5
    assert text.count("| reproduced |") >= 2


def test_table3_shape(paper):
    runs = paper[1]["runs"]
    shunt = [runs[f"t3-k{k}"]["shunt_pct"] for k in (500, 350, 330, 290, 270, 260, 235)]
    assert all(a >= b for a, b in zip(shunt, shunt[1:], strict=False))
    assert shunt[-1] == 0.0 and shunt[0] > 15.0
    times = [runs[f"t3-k{k}"]["t_shunt_s"] for k in (500, 350, 330, 290, 270, 260)]
    assert all(0.1 <= t <= 0.3 for t in times)


def test_gain_programmes_cut_slip_area(paper):
    runs = paper[1]["runs"]
    for constant in ("s1-k250", "t3-k235"):
        assert runs[constant]["slip_area_rad"] >= GAIN_PROGRAMME_FACTOR * \
            runs["gp-s1"]["slip_area_rad"]
    assert runs["s2-k150"]["slip_area_rad"] >= GAIN_PROGRAMME_FACTOR * \
        runs["gp-s2"]["slip_area_rad"]


def test_sensitivity_bounds(paper):
    runs = paper[1]["runs"]
    assert runs["mu-up"]["overshoot_pct"] <= FRICTION_OVERSHOOT_BOUND
    assert runs["mu-down"]["overshoot_pct"] <= FRICTION_OVERSHOOT_BOUND
    assert runs["lag-s1"]["overshoot_pct"] <= LAG_OVERSHOOT_BOUND
    assert runs["lag-s1"]["overshoot_pct"] < runs["s1-open"]["overshoot_pct"]


def test_bus_path_gives_the_same_numbers(tmp_path):
    mem = write_paper(tmp_path / "mem", reduced=True, jobs=2, progress=lambda *_: None)
    bus = write_paper(tmp_path / "bus", bus=True, reduced=True, jobs=2,
                      progress=lambda *_: None)
    for label, run in mem["runs"].items():
        other = bus["runs"][label]
        assert other["bus"] == run["control"]
        for key in ("overshoot_pct", "shunt_pct", "settling_s", "slip_area_rad", "relock_s"):
            assert other[key] == run[key], (label, key)


def test_sweep_cli_runs_in_parallel_and_prints_json():
    r = subprocess.run([sys.executable, "-m", "hil", "sweep", "tip-in", "--param",
                        "gain=235,500", "--param", "schedule=constant", "--jobs", "2",
                        "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [row["label"] for row in rows] == ["gain=235", "gain=500"]
    assert rows[1]["shunt_pct"] > rows[0]["shunt_pct"]


def test_sweep_needs_one_swept_parameter():
    r = subprocess.run([sys.executable, "-m", "hil", "sweep", "tip-in", "--param", "gain=250"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "exactly one NAME=V1,V2" in r.stderr
