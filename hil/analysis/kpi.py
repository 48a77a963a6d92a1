"""Key performance indicators of a tip-in / tip-out run, defined once for every path
(in-process, lock-step over CAN, real time).

All times are from the start of the event (``event_s``). On vehicle acceleration a (m/s^2):

* ``overshoot_pct`` = 100*(a_peak - a_final)/(a_final - a_initial): the shunt. a_peak is the
  extreme in the direction of the change (the maximum for a tip-in, the minimum for a tip-out);
  a_initial is the mean over the 0.1 s before the event, a_final the mean over the run's last
  0.5 s. Below 0.5 % it is reported as 0.0 and ``t_peak_s`` as null (the paper's "-").
* ``t_peak_s``: time of a_peak.
* ``shunt_pct`` and ``t_shunt_s``: the same for the first peak only (the paper's Table 3
  "overshoot"), within the first-peak window: the largest peak there the acceleration then
  falls from by 1 % of the step before it rises above it again (its prominence). A maximum
  at the window's end is a rise, and the highest point of a plateau that the hump later
  rises above is neither: 0.0 and null. The window (matrix v6) is 0.3 s for a tip-in (§4.1:
  the shunt is over in < 0.3 s; over the robustness matrix every tip-in's peak before 0.3 s
  comes by 0.25 s, and every one v5 read after it, 0.32 to 0.50 s, came after the clutch's
  slip was largest, as the clutch closed it: the closing's excess, the hump's) and 0.5 s for
  a tip-out (its shaft can float in the backlash gap for 0.36 s after its first peak: S3 in
  1st gear behind a 0.1 s actuator). With 0.5 s for both (v5) a tip-in's closing that rose
  before 0.5 s read as a first peak, 0 or 5.9 % as its top fell either side of 0.5 s (a T50
  tip-in in 1st gear, its closing's rise 0.23 s or 0.12 s), so the first-peak target asked
  for a later closing and a larger hump. v5 took the largest peak instead of the window's
  maximum (v4), which read a plateau's top 5.0 % or 0 as it fell at 0.49 or 0.51 s.
* ``oscillation_hz``: shuffle frequency, from the mean spacing of upward crossings of the
  straight line fitted to the second half of the run after the event (the drift of a with
  speed), while the swing exceeds 1 % of the step;
  null with fewer than two crossings.
* ``settling_s``: last time |a - a_final| exceeds 5 % of |a_final - a_initial| (the step size:
  a percentage of a tip-out's near-zero final value would measure drag drift, not shuffle).
* ``slip_area_rad`` = integral of |omega_e - n*omega_t| dt (paper §4's clutch-wear measure).
* ``slip_energy_j`` = integral of the clutch's friction power |Tc*slip| dt.
* ``peak_jerk_m_s3``: the largest |da/dt| after the event, with a over 10 ms windows (a finer
  derivative of a 1 ms plant measures the integrator, not the ride).
* ``hump_pct``: the re-engagement hump, the largest excess of a over the quasi-static
  acceleration after the first-peak window (0.3 s after a tip-in, 0.5 s after a tip-out),
  % of the step: the extra
  acceleration while the clutch closes, a separate thing from the shunt (against a_final it
  would count the aero drag the car gains meanwhile). 0.0 when a never rises above it. The
  quasi-static acceleration is the rigid, locked car's at the same engine torque and speeds
  where the trace has it (``accel_rigid_m_s2``, :mod:`plant.quasi_static`: every trace the
  plant records; matrix v4). Without it, the straight line fitted to the locked tail: from
  the later of relock + 0.2 s (the lock-up's own transient) and the run's second half, to
  the end, or a_final where that tail is shorter than 0.5 s, or the second half's line
  without the clutch's state. That line depends on the tail: after a late relock a_final's
  0.5 s still holds the lock-up and its shuffle, and a tail just over 0.5 s carries that
  shuffle into its line (`python bench/bench_hump_tail.py` reads the matrix both ways and on
  3 s and 3.7 s runs: S2 in 1st gear with mu - 15 %, relock 2.32 s, read 3.5 % against the
  line on 3 s and 5.5 % on 3.7 s, 5.0 / 5.1 % against the rigid car). (Matrix v2 fitted
  the second half whatever the relock, which takes the closing's end into the trend:
  ``python bench/bench_momentum_budget.py`` prints every nominal tip-in's readings.)
* ``residual_shuffle_pct``: half the peak-to-peak swing of a about the straight line fitted
  from 1 s after the event to the end, % of the step: what shuffle is left.
* ``overshoot_qs_pct``: the overshoot against the quasi-static acceleration at the peak's
  instant (the straight line fitted to the second half of the run, extrapolated back): the
  run's final value is lower than the peak's quasi-static value, by the aero drag the car
  gained meanwhile, so ``overshoot_pct`` overstates a late peak.
* ``relock_s``: time from which the clutch stays locked to the end (the plant's ``locked``
  state without regard to clamp: a torque-following clamp never returns to full); null if it
  never does.
* ``lockup_jerk_m_s3``: the largest |da/dt| (10 ms windows) within 0.1 s of the last instant
  the clutch went from slipping to locked; null if it never slipped.

Limits: assumes one event per run and a run long enough for the shuffle to die out in its last
0.5 s (the shipped scenarios leave 2.5 s after the event).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.signal import find_peaks

from plant.quasi_static import RIGID_ACCEL

__all__ = ["KPI_KEYS", "TIP_IN_WINDOW_S", "TIP_OUT_WINDOW_S", "compute_kpis",
           "first_peak_window_s", "trace_kpis"]

KPI_KEYS = ("overshoot_pct", "t_peak_s", "shunt_pct", "t_shunt_s", "hump_pct",
            "residual_shuffle_pct", "overshoot_qs_pct", "oscillation_hz", "settling_s",
            "slip_area_rad", "slip_energy_j", "peak_jerk_m_s3", "relock_s", "lockup_jerk_m_s3")

_NO_OVERSHOOT_PCT = 0.5
_JERK_WINDOW_S = 0.010


def _opt(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def compute_kpis(t_s: np.ndarray, accel_m_s2: np.ndarray, event_s: float, *,
                 slip_rad_s: np.ndarray | None = None,
                 clutch_loss_w: np.ndarray | None = None,
                 locked: np.ndarray | None = None,
                 accel_rigid_m_s2: np.ndarray | None = None) -> dict[str, Any]:
    """KPIs of one run sampled at ``t_s`` (uniform step). Missing optional series give null
    (``accel_rigid_m_s2``: the hump against a fitted line instead)."""
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    if t.ndim != 1 or t.shape != a.shape or t.size < 10:
        raise ValueError("t_s and accel_m_s2: expected two equal 1-D arrays of >= 10 samples")
    dt = float(t[1] - t[0])
    before = (t > event_s - 0.1) & (t <= event_s)
    after = t > event_s
    tail = t >= t[-1] - 0.5
    if not before.any() or not after.any():
        raise ValueError(f"event_s {event_s}: expected inside the run ({t[0]} .. {t[-1]} s)")
    a0 = float(a[before].mean())
    af = float(a[tail].mean())
    step = af - a0
    sign = 1.0 if step >= 0.0 else -1.0
    ta, aa = t[after], a[after]
    k = int(np.argmax(sign * aa))
    overshoot = 100.0 * (aa[k] - af) / step if step != 0.0 else 0.0
    t_peak: float | None = float(ta[k] - event_s)
    if overshoot < _NO_OVERSHOOT_PCT:
        overshoot, t_peak = 0.0, None
    shunt, t_shunt = _first_peak(ta - event_s, aa, af, step, sign)
    band = 0.05 * abs(step)
    outside = np.nonzero(np.abs(aa - af) > band)[0]
    settling = float(ta[outside[-1]] - event_s) if outside.size else 0.0
    freq = _oscillation_hz(ta - event_s, aa, step)
    jerk, lockup_jerk = _jerks(aa, dt, None if slip_rad_s is None else
                               np.asarray(slip_rad_s, dtype=float)[after])
    slip_area = float(np.sum(np.abs(slip_rad_s)) * dt) if slip_rad_s is not None else None
    slip_energy = float(np.sum(clutch_loss_w) * dt) if clutch_loss_w is not None else None
    relock = None if locked is None else _relock_s(
        np.asarray(locked, dtype=bool)[after], ta - event_s)
    residual, overshoot_qs = _against_the_trend(ta - event_s, aa, a0, step, k)
    hump = _hump(ta - event_s, aa, af, step, sign, locked is not None, relock) \
        if accel_rigid_m_s2 is None else \
        _excess_pct(ta - event_s, aa, np.asarray(accel_rigid_m_s2, dtype=float)[after], step, sign)
    return {
        "overshoot_pct": float(overshoot),
        "t_peak_s": _opt(t_peak),
        "shunt_pct": shunt,
        "t_shunt_s": t_shunt,
        "hump_pct": hump,
        "residual_shuffle_pct": residual,
        "overshoot_qs_pct": float(overshoot_qs) if overshoot > 0.0 else 0.0,
        "oscillation_hz": _opt(freq),
        "settling_s": settling,
        "slip_area_rad": slip_area,
        "slip_energy_j": slip_energy,
        "peak_jerk_m_s3": jerk,
        "relock_s": relock,
        "lockup_jerk_m_s3": lockup_jerk,
        "a_initial_m_s2": a0,
        "a_final_m_s2": af,
    }


#: the first-peak window after a tip-in and after a tip-out, s (see the module's docstring)
TIP_IN_WINDOW_S = 0.3
TIP_OUT_WINDOW_S = 0.5
#: a first peak's fall, share of the step: over a simulated trace's noise (none), under any
#: shunt Table 3 reads
_PEAK_PROMINENCE = 0.01
_LOCKUP_SETTLE_S = 0.2  # the lock-up's own transient (its jerk window is 0.1 s each side)
_LOCKED_TAIL_MIN_S = 0.5  # a trend needs over a shuffle period (1st gear: ~0.4 s)


def first_peak_window_s(step: float) -> float:
    """The first-peak window after the event (s) for a step of ``step`` (m/s^2; >= 0: a
    tip-in); the hump is read after it."""
    return TIP_IN_WINDOW_S if step >= 0.0 else TIP_OUT_WINDOW_S


def _against_the_trend(tau: np.ndarray, a: np.ndarray, a0: float, step: float,
                       k_peak: int) -> tuple[float, float]:
    """(residual shuffle %, overshoot against the quasi-static value %): see the module's
    docstring. The quasi-static trend is the line fitted to the run's second half."""
    late_half = tau >= 0.5 * tau[-1]
    trend = np.polyfit(tau[late_half], a[late_half], 1)
    resid = tau >= 1.0
    residual = 0.0
    if resid.sum() > 2 and step != 0.0:  # about the straight line of that window itself
        dev = a[resid] - np.polyval(np.polyfit(tau[resid], a[resid], 1), tau[resid])
        residual = 50.0 * float(np.ptp(dev)) / abs(step)
    qs = float(np.polyval(trend, tau[k_peak]))
    overshoot_qs = 100.0 * (a[k_peak] - qs) / (qs - a0) if qs != a0 else 0.0
    return residual, overshoot_qs


def _hump(tau: np.ndarray, a: np.ndarray, a_final: float, step: float, sign: float,
          locked_known: bool, relock_s: float | None) -> float:
    """The hump % against the locked tail's trend, against ``a_final`` where the tail is too
    short for one, or (``locked_known`` False) against the second half's line (see the
    module's docstring)."""
    start = 0.5 * tau[-1]
    if locked_known and relock_s is not None:
        start = max(start, relock_s + _LOCKUP_SETTLE_S)
    tail = tau >= start
    if locked_known and (relock_s is None or tau[-1] - start < _LOCKED_TAIL_MIN_S):
        reference = np.full_like(tau, a_final)
    else:
        reference = np.polyval(np.polyfit(tau[tail], a[tail], 1), tau)
    return _excess_pct(tau, a, reference, step, sign)


def _excess_pct(tau: np.ndarray, a: np.ndarray, reference: np.ndarray, step: float,
                sign: float) -> float:
    """The hump %: the largest excess of ``a`` over ``reference`` (the quasi-static
    acceleration, the rigid car's or a fitted line) after the first-peak window."""
    late = tau > first_peak_window_s(step)
    if not late.any() or step == 0.0:
        return 0.0
    return max(0.0, 100.0 * float(np.max(sign * (a[late] - reference[late]))) / abs(step))


def _oscillation_hz(tau: np.ndarray, a: np.ndarray, step: float) -> float | None:
    """The shuffle's frequency from upward crossings of the straight line fitted after the
    event (the slow fall of acceleration with speed, aero, would bias crossings of a fixed
    level), while the swing is above 1 % of the step."""
    late = tau >= 0.5 * tau[-1]  # the shuffle has mostly died out there
    fit = np.polyfit(tau[late], a[late], 1)
    dev = a - np.polyval(fit, tau)
    big = np.nonzero(np.abs(dev) > 0.01 * abs(step))[0]
    if not big.size:
        return None
    dev = dev[big[0]:big[-1] + 1]
    tt = tau[big[0]:big[-1] + 1]
    up = np.nonzero((dev[:-1] < 0.0) & (dev[1:] >= 0.0))[0]
    return 1.0 / float(np.mean(np.diff(tt[up]))) if up.size >= 2 else None


def _jerks(a: np.ndarray, dt: float, slip: np.ndarray | None
           ) -> tuple[float | None, float | None]:
    """Peak jerk over 10 ms means after the event, and the peak within 0.1 s of the last
    lock-up (the slip reaching 0)."""
    w = max(1, int(round(_JERK_WINDOW_S / dt)))
    n_win = a.size // w
    if n_win < 2:
        return None, None
    a_win = a[: n_win * w].reshape(n_win, w).mean(axis=1)
    jerk_series = np.abs(np.diff(a_win)) / (w * dt)
    jerk = float(np.max(jerk_series))
    if slip is None:
        return jerk, None
    locks = np.nonzero((slip[:-1] != 0.0) & (slip[1:] == 0.0))[0]
    if not locks.size:
        return jerk, None
    k_lock = int(locks[-1]) + 1
    lo = max(0, (k_lock - int(0.1 / dt)) // w)
    hi = min(jerk_series.size, (k_lock + int(0.1 / dt)) // w + 1)
    return jerk, (float(np.max(jerk_series[lo:hi])) if hi > lo else None)


def _relock_s(locked: np.ndarray, tau: np.ndarray) -> float | None:
    """Time after the event from which the clutch stays locked (None: not by the end of the
    run)."""
    if not locked[-1]:
        return None
    not_ok = np.nonzero(~locked)[0]
    return 0.0 if not not_ok.size else float(tau[not_ok[-1] + 1])


def _first_peak(tau: np.ndarray, a: np.ndarray, a_final: float, step: float,
                sign: float) -> tuple[float, float | None]:
    w = tau <= first_peak_window_s(step)
    if step == 0.0 or w.sum() < 3:
        return 0.0, None
    # prominence from the whole trace: a peak's fall may come after the window's end
    peaks, _ = find_peaks(sign * a, prominence=_PEAK_PROMINENCE * abs(step))
    peaks = peaks[w[peaks]]
    if peaks.size == 0:
        return 0.0, None
    k = int(peaks[np.argmax(sign * a[peaks])])
    pct = 100.0 * (a[k] - a_final) / step
    if pct < _NO_OVERSHOOT_PCT:
        return 0.0, None
    return float(pct), float(tau[k])


def trace_kpis(trace: Any) -> dict[str, Any]:
    """KPIs of a recorded run (a :class:`hil.rig.mil.Trace` or anything with the same series)."""
    try:
        rigid = trace[RIGID_ACCEL]
    except KeyError:  # a trace recorded before the plant recorded it
        rigid = None
    return compute_kpis(trace["t_s"], trace["accel_m_s2"], trace.scenario.event_s,
                        slip_rad_s=trace["slip_rad_s"], clutch_loss_w=trace["clutch_loss_w"],
                        locked=np.asarray(trace["slip_rad_s"]) == 0.0,
                        accel_rigid_m_s2=rigid)
