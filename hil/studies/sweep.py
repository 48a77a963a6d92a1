"""Runs of one scenario with parameters varied, on Dask (:mod:`hil.studies.engine`).

A :class:`Case` is a scenario reference and ``NAME=VALUE`` parameters (the ``--param`` names of
``hil run``); :func:`run_case` runs it in-process (or over the lock-step rig on ``virtual``
with ``bus=True``) and returns its KPIs and, if asked, some of its series for plots.
:func:`run_cases` sends cases to Dask workers with progress on stderr.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ecu.calibration import Calibration
from hil.analysis.kpi import trace_kpis
from hil.errors import UsageError
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig import run_rig
from hil.rig.mil import run
from hil.spec import BusSpec, RunSpec
from hil.studies.engine import ClusterSpec, Progress, run_study
from plant.compiled import use_compiled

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
    calibration: str = ""  # a whole calibration as JSON (Calibration.to_json); "" = computed


def run_case(case: Case) -> dict[str, Any]:
    """KPIs (and the ``keep`` series) of one case."""
    scen_over, model_over, ecu_over = parse_params(case.params)
    scenario = scenario_with(case.scenario, scen_over)
    if not case.control:
        cal = None
    elif case.calibration:
        cal = Calibration.from_json(case.calibration)
    else:
        cal = build_calibration(ecu_over)
    if case.bus and cal is not None:
        trace = run_rig(RunSpec(scenario, cal, "lockstep", model_over,
                                BusSpec("virtual"))).trace
    else:
        # a study's worker runs many runs: the compiled plant's start-up is paid once
        trace = run(scenario, cal, compiled=use_compiled(0, many_runs=True), **model_over)
    out: dict[str, Any] = {"label": case.label, "scenario": scenario.name,
                           "params": list(case.params), "control": case.control,
                           "bus": case.bus and cal is not None, **trace_kpis(trace)}
    if case.keep:
        out["series"] = {k: np.asarray(trace[k])[::_PLOT_STEP] for k in case.keep
                         if k in trace.series}
    return out


def run_cases(cases: Sequence[Case], jobs: int | None = None,
              progress: Callable[[int, int], None] | None = None, *,
              cluster: ClusterSpec | None = None,
              results: str | Path | None = None) -> list[dict[str, Any]]:
    """All cases, in order, on Dask: ``cluster`` (default a local cluster of ``jobs``
    workers, every core if ``None``); ``progress(done, fresh)`` defaults to a line on stderr;
    ``results``: stream to (and resume from) this JSON-lines file."""
    cluster = cluster or ClusterSpec(workers=jobs)
    return run_study(run_case, list(cases), cluster, results,
                     Progress(len(cases)) if progress is None else progress)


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
