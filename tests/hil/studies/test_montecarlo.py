"""Monte Carlo: reproducible draws (run i's parameters depend only on the seed and i), the
distributions a user types, the statistics, and a small study end to end with its resume."""

import json

import numpy as np
import pytest

from hil.cli import main
from hil.errors import UsageError
from hil.studies.montecarlo import (
    DEFAULT_DISTRIBUTIONS,
    KPI_LIMITS,
    Distribution,
    draw_cases,
    drawn,
    parse_distribution,
    summarise,
    wilson,
)
from hil.studies.sweep import Case


def test_run_i_draws_the_same_parameters_whatever_the_study_size():
    small = draw_cases("tip-in", 5, 7, DEFAULT_DISTRIBUTIONS)
    large = draw_cases("tip-in", 50, 7, DEFAULT_DISTRIBUTIONS)
    assert small == large[:5]
    assert draw_cases("tip-in", 5, 8, DEFAULT_DISTRIBUTIONS) != small  # the seed matters
    assert len({c.params for c in large}) == 50


def test_draws_stay_inside_the_stated_distributions():
    cases = draw_cases("tip-in", 300, 1, DEFAULT_DISTRIBUTIONS)
    values = {name: np.array([drawn(c)[name] for c in cases]) for name in DEFAULT_DISTRIBUTIONS}
    assert 1400 <= values["mass_kg"].min() and values["mass_kg"].max() <= 1850
    assert values["mass_kg"].max() - values["mass_kg"].min() > 400  # the range is used
    assert set(np.round(values["input_delay_s"] * 1000)) == set(range(11))  # 1 ms steps
    assert -0.05 <= values["grade_rad"].min() < -0.04 and 0.04 < values["grade_rad"].max()


@pytest.mark.parametrize(("item", "kind", "args"), [
    ("mass_kg=uniform(1500, 1600)", "uniform", (1500.0, 1600.0)),
    ("mu_scale=normal(1.0,0.05)", "normal", (1.0, 0.05)),
    ("actuator_tau_s=choice(0, 0.05, 0.1)", "choice", (0.0, 0.05, 0.1)),
    ("grade_rad=fixed(0.02)", "fixed", (0.02,)),
])
def test_a_distribution_is_read_as_typed(item, kind, args):
    assert parse_distribution(item)[1] == Distribution(kind, args)


@pytest.mark.parametrize(("item", "message"), [
    ("mass=uniform(1,2)", "expected NAME=DIST with NAME one of"),
    ("mass_kg=uniform(1500)", "expected uniform"),
    ("mass_kg=gauss(1, 2)", "expected uniform"),
    ("mass_kg=uniform(100, 1600)", "100 outside mass_kg's range"),
])
def test_a_bad_distribution_is_one_clear_error(item, message):
    with pytest.raises(UsageError, match=message.replace("(", r"\(")):
        parse_distribution(item)


def test_the_wilson_interval():
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)


def test_exceedances_count_every_run_beyond_the_limit_and_every_run_without_a_kpi():
    limit = KPI_LIMITS["overshoot_pct"]
    cases = [Case("tip-in", (f"mass_kg={1400 + i}",)) for i in range(6)]
    results = [{"overshoot_pct": v, "relock_s": 1.0, "slip_energy_j": 10.0,
                "settling_s": 1.0, "slip_area_rad": float(i)}
               for i, v in enumerate([1.0, limit, limit + 1, 40.0, None, 2.0])]
    s = summarise(cases, results, worst=2)
    assert s["limits"]["overshoot_pct"]["exceeded"] == 3  # limit+1, 40, and the missing one
    assert s["kpis"]["overshoot_pct"]["missing"] == 1
    assert [w["run"] for w in s["worst"]] == [4, 3]  # missing first, then the largest
    assert s["worst"][1]["replay"] == "hil run tip-in --mil --param mass_kg=1403"
    assert s["kpis"]["slip_area_rad"]["most_sensitive_to"] == "mass_kg"
    assert s["kpis"]["slip_area_rad"]["spearman"] == pytest.approx(1.0)


def test_the_first_peak_and_the_hump_are_summarised_and_held_to_the_matrix_targets():
    """A clutch weaker than calibrated humps more, a stronger one first-peaks more: the study
    reports both apart from the overshoot, which mixes the two peaks, each against the
    robustness matrix's worst-case target."""
    cases = [Case("tip-in", (f"mu_scale={0.9 + 0.05 * i}",)) for i in range(4)]
    results = [{"overshoot_pct": 6.0, "shunt_pct": p, "hump_pct": h, "relock_s": 1.5,
                "slip_energy_j": 900.0, "settling_s": 1.0, "slip_area_rad": 20.0}
               for h, p in ((6.5, 0.0), (5.5, 0.0), (4.0, 7.9), (3.0, 8.1))]
    s = summarise(cases, results)
    assert s["limits"]["hump_pct"]["exceeded"] == 2
    assert s["limits"]["shunt_pct"] == {**s["limits"]["shunt_pct"], "limit": 8.0,
                                        "exceeded": 1, "probability": 0.25}
    assert s["kpis"]["hump_pct"]["max"] == 6.5 and s["kpis"]["shunt_pct"]["max"] == 8.1
    assert s["kpis"]["hump_pct"]["most_sensitive_to"] == "mu_scale"
    assert s["kpis"]["hump_pct"]["spearman"] == pytest.approx(-1.0)
    assert "hump_pct" in s["worst"][0]


@pytest.mark.slow  # Dask workers
def test_a_small_study_end_to_end_and_resumed(tmp_path, capsys):
    out = tmp_path / "mc"
    args = ["montecarlo", "tip-in", "--n", "6", "--seed", "3", "--jobs", "2", "--out",
            str(out), "--dist", "actuator_tau_s=fixed(0.05)", "--json"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["runs"] == 6 and first["distributions"]["actuator_tau_s"] == "fixed(0.05)"
    for name in ("README.md", "index.html", "montecarlo.json", "distributions.png",
                 "sensitivity.png"):
        assert (out / name).stat().st_size > 0, name
    index = (out / "index.html").read_text()
    assert 'src="distributions.png"' in index and "<table>" in index
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 6
    assert main(args) == 0  # the same command again: nothing left to run
    assert json.loads(capsys.readouterr().out)["kpis"] == first["kpis"]
    assert (out / "results.jsonl").read_text().splitlines() == lines
    assert "hil run tip-in --mil" in (out / "README.md").read_text()


@pytest.mark.slow  # Dask workers
def test_every_car_runs_the_calibration_file_given_and_its_replays_name_it(tmp_path, capsys):
    from hil.params import build_calibration

    paper = tmp_path / "paper.json"
    build_calibration({"law": "paper"}).save(paper)
    runs = {}
    for name, extra in (("shipped", []), ("paper", ["--calibration", str(paper)])):
        assert main(["montecarlo", "tip-in", "--n", "2", "--seed", "3", "--jobs", "1",
                     "--out", str(tmp_path / name), "--json", *extra]) == 0
        runs[name] = json.loads(capsys.readouterr().out)
    assert runs["paper"]["kpis"]["slip_energy_j"] != runs["shipped"]["kpis"]["slip_energy_j"]
    assert all(w["replay"].endswith(f"--calibration {paper}")
               for w in runs["paper"]["worst"])
    assert f"--calibration {paper}" in (tmp_path / "paper" / "README.md").read_text()


def test_a_calibration_file_that_is_not_one_is_refused_before_any_run(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["montecarlo", "tip-in", "--n", "2", "--calibration", str(bad),
                 "--out", str(tmp_path / "mc")]) != 0
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"hil: error: --calibration {bad}: ") and "\n" not in err
    assert not (tmp_path / "mc").exists()
