"""``hil model --gear N [--json]``: the design model's numbers (Eqs. 17-25)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from hil.cli.output import print_table
from hil.errors import UsageError
from plant.params import default_params


def add_parser(sub: Any) -> None:
    p = sub.add_parser("model", help="design-model transfer functions for a gear")
    p.add_argument("--gear", type=int, default=1, help="gear 1-3 (default 1)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        from plant.design_model import design_model  # scipy.signal: 0.75 s to import

        dm = design_model(default_params(), args.gear)
    except ValueError as exc:
        raise UsageError(f"--gear: {exc}") from None
    d = dm.as_dict()
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    rows = {k: v for k, v in d.items() if not isinstance(v, dict)}
    rows["y/Tf"] = _fmt_tf(d["tf_engine"])
    rows["y/Tt"] = _fmt_tf(d["tf_load"])
    print_table(f"design model, gear {dm.gear} (y = wheel acceleration, rad/s^2)", rows)
    return 0


def _fmt_tf(tf: Any) -> str:
    def poly(c: list[float]) -> str:
        deg = len(c) - 1
        return " + ".join(f"{x:.6g}" + (f" s^{deg - i}" if deg - i > 1 else " s" if deg - i == 1
                                        else "") for i, x in enumerate(c))
    return f"({poly(tf['num'])}) / ({poly(tf['den'])})"
