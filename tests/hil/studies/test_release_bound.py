"""The release oracle (hil/studies/release_bound.py): with the nominal actuator it isolates a
tip-out almost entirely; with a 0.1 s actuator even it overshoots the 5 % tip-out target in
every gear, and the slower the actuator the higher its first peak. Held to a sampled ECU's
causality (it acts at the first task period whose inputs show the pedal), it is the bound of
a slow tip-out's misses. ``hil robust`` puts it beside the ECU's figure for every
slow-actuator tip-out."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hil.params import build_calibration
from hil.studies import robust
from hil.studies.release_bound import (
    MARGIN,
    ecu_handicaps,
    oracle_tip_out,
    sampled_detect_s,
    slow_tip_outs,
)


def test_with_the_nominal_actuator_the_oracle_isolates_the_tip_out():
    result = oracle_tip_out(robust.RobustCase("S3", 1, "nominal"))
    assert result.shunt_pct < 1.0 and result.locked_s < 0.025


@pytest.mark.parametrize("gear", robust.GEARS)
def test_a_tenth_of_a_second_actuator_leaves_even_the_oracle_above_the_target(gear):
    fast, medium, slow = (oracle_tip_out(robust.RobustCase("S3", gear, p)).shunt_pct
                          for p in ("nominal", "lag-50ms", "lag-100ms"))
    assert slow > 5.0  # the tip-out target
    assert fast < medium < slow


def test_an_ecu_blind_to_the_friction_loses_to_a_slow_actuator_only():
    """The idle clamp that keeps a clutch 15 % weaker than calibrated locked: behind a 50 ms
    actuator the oracle still releases in time (3.0 % as with 2 %, measured), behind a 0.1 s
    one it starts further above the falling torque (12.6 -> 19.7 % in 1st gear)."""
    for perturbation, worse in (("lag-50ms", False), ("lag-100ms", True)):
        case = robust.RobustCase("S3", 1, perturbation)
        seeing, blind = oracle_tip_out(case).shunt_pct, oracle_tip_out(case, blind=True).shunt_pct
        assert (blind > seeing + 3.0) == worse, (perturbation, seeing, blind)
        assert blind > seeing - 0.5


def test_the_ecus_detection_and_idle_clamp_together_lose_the_race_to_a_50_ms_actuator():
    """bench/bench_release_race.py's finding: the oracle given the ECU's former 21 ms
    detection and idle clamp (1.28x the engine torque's capacity in 1st gear) peaked as that
    ECU did (12.6 %, measured), either alone about as the oracle (3.0 -> 4.2 / 3.1 %): the
    reason the feed-forward law now starts a tip-out a window sooner from a lower clamp."""
    case = robust.RobustCase("S3", 1, "lag-50ms")
    base = oracle_tip_out(case).shunt_pct
    assert oracle_tip_out(case, idle_factor=1.0 + MARGIN).shunt_pct == base
    late, high = (oracle_tip_out(case, detect_s=0.021).shunt_pct,
                  oracle_tip_out(case, idle_factor=1.28).shunt_pct)
    both = oracle_tip_out(case, detect_s=0.021, idle_factor=1.28).shunt_pct
    assert max(late, high) < base + 2.0 < both - 5.0


@pytest.mark.parametrize("perturbation, period_ms", [("lag-100ms", 10), ("worst-lively", 20)])
def test_the_sampled_oracle_acts_a_period_and_the_delay_after_the_pedal(perturbation, period_ms):
    """The first task period whose inputs show the moved pedal: 10 ms after it, 20 ms behind
    10 ms of input delay. The ECU first reports TIP_OUT then, a plant step later on the
    trace: it acts as early as its inputs allow."""
    case = robust.RobustCase("S3", 1, perturbation)
    detect = sampled_detect_s(case, 0.010)
    assert detect == pytest.approx(period_ms * 1e-3)
    ecu_detect, _ = ecu_handicaps(case, build_calibration({}))
    assert ecu_detect == pytest.approx(detect + 0.001)


def test_a_periods_sampling_sends_a_slow_actuators_tip_out_through_the_backlash_gap():
    """S3 in 1st gear behind 0.1 s: acting at the pedal's instant the oracle keeps the shaft
    out of the gap (a hump under 1 %); a period later it cannot, and the swing through the
    gap humps over the 5 % target (13.6 %, measured), with a higher first peak."""
    case = robust.RobustCase("S3", 1, "lag-100ms")
    instant = oracle_tip_out(case)
    sampled = oracle_tip_out(case, detect_s=sampled_detect_s(case, 0.010))
    assert instant.hump_pct < 1.0 < 5.0 < sampled.hump_pct
    assert sampled.shunt_pct > instant.shunt_pct


def test_only_tip_outs_with_a_slow_actuator_are_bounded():
    chosen = {c.label for c in slow_tip_outs(robust.cases())}
    assert "S3/g1/lag-100ms" in chosen and "S3/g2/worst-slow" in chosen
    assert "S3/g1/nominal" not in chosen and "S3/g1/fast-delay" not in chosen
    assert not [c for c in chosen if not c.startswith("S3/")]


def test_hil_robust_reports_the_ecu_against_the_oracle(tmp_path):
    done = subprocess.run([sys.executable, "-m", "hil", "robust", "--scenario", "S3",
                           "--gear", "1", "--perturbation", "lag-100ms", "--perturbation",
                           "nominal", "--jobs", "1", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    page = (tmp_path / "README.md").read_text(encoding="utf-8")
    assert "release oracle" in page
    row = next(line for line in page.splitlines() if line.startswith("| S3/g1/lag-100ms | ")
               and line.count("|") == 13)
    ecu, oracle = (float(v) for v in row.split("|")[2:4])
    blind, detect_ms, factor, handicapped, sampled = (float(v) for v in row.split("|")[6:11])
    # the ECU at the oracle's 12.6 % since hil tune cut the idle offset to 7.2 N m (25.1 %
    # at 24.6 N m, above the blind oracle's 19.7 %)
    assert blind > oracle > 5.0 and ecu > 5.0
    assert 0.0 < detect_ms <= 20.0 and factor > 1.0 and handicapped > oracle
    assert sampled > oracle
    # the miss is out of reach: the sampled oracle misses the 8 % first-peak target too
    bounded = [line for line in page.splitlines() if line.startswith("| `shunt_pct` | "
                                                                       "S3/g1/lag-100ms |")]
    assert len(bounded) == 1 and bounded[0].endswith("| yes |")
    index = (tmp_path / "index.html").read_text(encoding="utf-8")  # the same, as a page
    assert "release oracle" in index and 'src="heatmap.png"' in index
