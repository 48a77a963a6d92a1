"""The closing oracle: a controller that knows the plant and has no delay, on the plant itself.
Its strategy meets the three tip-in targets where the ECU misses one (T50 in 3rd gear), a
larger excess relocks sooner and humps more, and the grid's best points are picked by the
targets."""

from __future__ import annotations

from hil.studies import robust
from hil.studies.closing_oracle import OraclePoint, Strategy, best_point, oracle_tip_in

CASES = {c.label: c for c in robust.cases()}
#: T50 in 3rd gear, where an earlier ECU humped 5.24 % (the shipped one 3.72 %: docs/robust)
GENTLE = Strategy(drop=0.64, rise_nm_s=450.0, excess_nm=1.2, hold_s=0.25, excess_in_s=0.3)


def test_the_oracle_slips_closes_and_relocks_within_the_three_targets():
    q = oracle_tip_in(CASES["T50/g3/nominal"], GENTLE)
    assert q.meets(3.0, 5.0, 1.5), q
    assert q.slip_energy_j > 10.0  # it did slip: a locked clutch would read the open loop's


def test_a_larger_excess_relocks_sooner_and_humps_more():
    case = CASES["T50/g1/nominal"]
    small, large = (oracle_tip_in(case, Strategy(0.8, 450.0, e, 0.25, 0.3)) for e in (1.5, 2.4))
    assert small.relock_s is not None and large.relock_s is not None
    assert large.relock_s < small.relock_s - 0.1
    assert large.hump_pct > small.hump_pct + 0.5


def _point(shunt: float, hump: float, relock: float | None) -> OraclePoint:
    return OraclePoint(GENTLE, shunt, hump, relock, 100.0)


def test_the_best_point_is_the_least_hump_that_meets_shunt_and_relock():
    points = [_point(2.0, 6.0, 1.4), _point(4.0, 3.0, 1.4), _point(1.0, 5.5, 1.45),
              _point(0.5, 2.0, 1.9), _point(0.0, 1.0, None)]
    best = best_point(points, 3.0, 5.0, 1.5)
    assert best["least_hump"] == points[2]  # 4 % shunt, 1.9 s and no relock are out
    assert best["all_targets"] is False
    assert best_point(points + [_point(2.9, 4.9, 1.5)], 3.0, 5.0, 1.5)["all_targets"]
