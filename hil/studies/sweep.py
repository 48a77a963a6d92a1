"""Runs of one scenario with parameters varied, in parallel over the machine's cores.

A :class:`Case` is a scenario reference and ``NAME=VALUE`` parameters (the ``--param`` names of
``hil run``); :func:`run_case` runs it in-process (or over the lock-step rig on ``virtual``
with ``bus=True``) and returns its KPIs and, if asked, some of its series for plots.
:func:`run_cases` fans cases out to worker processes with a progress bar on stderr.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil.analysis.kpi import trace_kpis
from hil.errors import UsageError
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig import run_rig
from hil.rig.mil import run
from hil.spec import BusSpec, RunSpec

__all__ = ["Case", "expand_sweep", "run_case", "run_cases"]

_PLOT_STEP = 2  # keep every 2nd plant step (2 ms) of a series asked for


@dataclass(frozen=True)
class Case:
    scenario: str
    params: tuple[str, ...] = ()
    control: bool = True
    bus: bool = False
    keep: tuple[str, ...] = field(default=(), compare=False)
    label: str = ""


def run_case(case: Case) -> dict[str, Any]:
    """KPIs (and the ``keep`` series) of one case."""
    scen_over, model_over, ecu_over = parse_params(case.params)
    scenario = scenario_with(case.scenario, scen_over)
    cal = build_calibration(ecu_over) if case.control else None
    if case.bus and cal is not None:
        trace = run_rig(RunSpec(scenario, cal, "lockstep", model_over,
                                BusSpec("virtual"))).trace
    else:
        trace = run(scenario, cal, **model_over)
    out: dict[str, Any] = {"label": case.label, "scenario": scenario.name,
                           "params": list(case.params), "control": case.control,
                           "bus": case.bus and cal is not None, **trace_kpis(trace)}
    if case.keep:
        out["series"] = {k: np.asarray(trace[k])[::_PLOT_STEP] for k in case.keep
                         if k in trace.series}
    return out


def _progress(done: int, total: int) -> None:
    width = 30
    filled = width * done // total
    sys.stderr.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run_cases(cases: Sequence[Case], jobs: int | None = None,
              progress: Callable[[int, int], None] | None = _progress) -> list[dict[str, Any]]:
    """All cases, in order, on ``jobs`` worker processes (default: every core)."""
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(cases)))
    results: list[dict[str, Any]] = []
    if jobs == 1:
        for i, case in enumerate(cases):
            results.append(run_case(case))
            if progress:
                progress(i + 1, len(cases))
        return results
    ctx = multiprocessing.get_context("spawn")  # no fork of a process that may hold threads
    with ctx.Pool(jobs) as pool:
        for i, res in enumerate(pool.imap(run_case, cases)):
            results.append(res)
            if progress:
                progress(i + 1, len(cases))
    return results


def expand_sweep(items: Sequence[str]) -> tuple[str, list[str], list[str]]:
    """``NAME=V1,V2,...`` (one swept name) plus fixed ``NAME=V`` -> (name, values, fixed)."""
    swept = [i for i in items if "," in i.partition("=")[2]]
    if len(swept) != 1:
        raise UsageError("--param: expected exactly one NAME=V1,V2,... to sweep "
                         f"(got {len(swept)})")
    name, _, values = swept[0].partition("=")
    fixed = [i for i in items if i is not swept[0]]
    vals = [v.strip() for v in values.split(",") if v.strip()]
    parse_params([f"{name}={v}" for v in vals] + fixed)  # validate everything up front
    return name, vals, fixed
