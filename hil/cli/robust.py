"""``hil robust [--out DIR] [--json] [--check] [--calibration FILE] [--scenario S ...]
[--gear N ...] [--perturbation P ...] [--jobs N] [--scheduler ADDR] [--dashboard]``: the
robustness benchmark; with ``--check`` exit status 1 when a target is missed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from hil.cli import ecu_core
from hil.cli.cluster import add_cluster_args, cluster_from
from hil.errors import UsageError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("robust", help="the robustness benchmark: every case against its "
                                      "targets")
    p.add_argument("--out", metavar="DIR", help="README.md, robust.json, heatmap.png")
    p.add_argument("--json", action="store_true")
    p.add_argument("--check", action="store_true", help="exit status 1 if a target is missed")
    p.add_argument("--calibration", metavar="FILE", help="a calibration file (default: the "
                                                          "shipped calibration)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="an ECU calibration choice, as for hil run (law, gain, schedule, ...)")
    p.add_argument("--scenario", action="append", default=[], help="only these scenarios")
    p.add_argument("--gear", action="append", type=int, default=[], help="only these gears")
    p.add_argument("--perturbation", action="append", default=[],
                   help="only these perturbations")
    add_cluster_args(p)
    ecu_core.add_argument(p)
    p.set_defaults(func=run)


def check_names(args: argparse.Namespace, *options: tuple[str, Any]) -> None:
    """Each ``--OPTION`` value among the matrix's names, or one clear error."""
    for option, known in options:
        bad = [v for v in getattr(args, option) if v not in known]
        if bad:
            raise UsageError(f"--{option} {bad[0]}: expected one of "
                             f"{', '.join(map(str, known))}")


def run(args: argparse.Namespace) -> int:
    from hil.params import build_calibration, parse_params
    from hil.studies import robust
    from hil.studies.robust_report import write_report

    check_names(args, ("scenario", robust.SCENARIOS), ("gear", robust.GEARS),
                ("perturbation", robust.PERTURBATIONS))
    scen, model, ecu = parse_params(args.param)
    if scen or model:
        raise UsageError(f"--param {next(iter({**scen, **model}))}: expected an ECU parameter "
                         "(the matrix sets the scenario's and the plant's)")
    cal = build_calibration(ecu, args.calibration)
    selected = robust.cases(args.scenario, args.gear, args.perturbation)
    # (no results file to resume from: 225 runs take seconds, and a fresh run is what the
    # page says it is)
    results = robust.run_matrix(selected, cal.to_json(), cluster_from(args))
    summary = robust.summary(results, args.calibration, args.param)
    from hil.studies.release_bound import bound_rows  # the slow-actuator tip-outs' floor

    summary["release_oracle"] = bound_rows(selected, {c["case"]: c for c in summary["cases"]},
                                           cal)
    from hil.studies.hump_floor import floor_rows  # what the tip-ins' slip allows

    summary["hump_floor"] = floor_rows(selected, cal, {m["case"] for m in summary["misses"]
                                                       if m["kpi"] == "hump_pct"})
    if args.out:
        write_report(Path(args.out), summary, "hil " + " ".join(sys.argv[1:]))
    if args.json:
        print(json.dumps(summary, indent=2))
        return 1 if args.check and summary["misses"] else 0
    print(f"robustness benchmark v{summary['matrix_version']}: {len(results)} cases, "
          f"{len(summary['misses'])} misses")
    for kpi, w in summary["worst"].items():
        value = "never" if w["value"] is None else f"{w['value']:.3g}"
        print(f"  worst {kpi:>20}: {value:>8} in {w['case']}")
    if args.out:
        print(f"wrote {args.out}/README.md")
    return 1 if args.check and summary["misses"] else 0
