"""``hil busload [--json]``: the worst-case bus load of the DBC's cycle times."""

from __future__ import annotations

import argparse
import json
from typing import Any

from dbc.busload import bus_load
from dbc.network import load_network


def add_parser(sub: Any) -> None:
    p = sub.add_parser("busload", help="worst-case bus load of the DBC's cycle times")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    net = load_network()
    load = bus_load(net)
    if args.json:
        print(json.dumps({"bitrate_bit_s": load.bitrate_bit_s, "total_pct": 100 * load.total,
                          "per_message_pct": {k: 100 * v for k, v in load.per_message.items()}},
                         indent=2))
        return 0
    print(f"worst-case bus load at {load.bitrate_bit_s // 1000} kbit/s "
          f"(bit stuffing worst case, {net.path.name})")
    for name, frac in load.per_message.items():
        spec = net.spec(name)
        print(f"  0x{spec.frame_id:03X} {name:<17} {spec.length} B every "
              f"{spec.cycle_s * 1e3:5.0f} ms  {100 * frac:5.2f} %")
    print(f"  total{'':<37}{100 * load.total:5.2f} %")
    return 0
