"""MDF4 (ASAM MDF 4.10) recordings of a run, through asammdf (the ``mdf`` extra).

A run's ``run.mf4`` holds two things:

* the raw bus log, written by python-can's ``MF4Writer`` in ASAM's bus-logging layout
  (``CAN_DataFrame`` channel groups), on the log's own clock exactly as ``run.blf`` is: the
  bus's clock in lock-step, the wall clock in real time. ``hil decode run.mf4`` reads it as it
  reads any python-can log, and gives the same statistics as ``run.blf``;
* one channel group per DBC message (its acquisition name), the message's signals in physical
  units with the DBC's units, comments and value tables, on **simulation time** (``time``, s,
  0 = the scenario's start; the pre-roll is negative), the same values as ``decoded.csv``.

python-can imports asammdf on ``import can`` when it is installed (0.5 s per process on this
VM), so it is an extra, not a core dependency; without it a ``.mf4`` log is refused with the
package's name and ``--out`` skips ``run.mf4`` and says so.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import can
import numpy as np

from dbc.network import Network, load_network
from hil.analysis.decode import DecodedLog, decode_log
from hil.errors import HilError

__all__ = ["MDF_MISSING", "BufferedMf4Writer", "add_decoded_signals", "mdf_available",
           "require_mdf"]

MDF_MISSING = "MDF4 needs the asammdf package: pip install 'antishuffle-hil[mdf]'"


def mdf_available() -> bool:
    return importlib.util.find_spec("asammdf") is not None


def require_mdf(what: str) -> None:
    """Refuse ``what`` (an option and its file) with the missing package's name."""
    if not mdf_available():
        raise HilError(f"{what}: {MDF_MISSING}")


class BufferedMf4Writer(can.Listener):
    """python-can's ``MF4Writer``, fed at the end of the run: the run only appends each frame
    to a list (asammdf's per-frame ``extend`` costs the real-time loop's listener tens of
    microseconds), and the writer, created now, puts every frame after its start time."""

    def __init__(self, path: str | Path) -> None:
        require_mdf(f"--log {path}")
        self.path = Path(path)
        self._writer = can.MF4Writer(str(self.path))
        self._frames: list[can.Message] = []

    def on_message_received(self, msg: can.Message) -> None:
        self._frames.append(msg)

    def stop(self) -> None:
        frames, self._frames = self._frames, []
        for msg in frames:
            self._writer.on_message_received(msg)
        self._writer.stop()


def add_decoded_signals(mf4_path: str | Path, net: Network | None = None,
                        decoded: DecodedLog | None = None) -> None:
    """Add the DBC-decoded signals of the raw bus log in ``mf4_path`` to the same file, one
    channel group per message on simulation time. Written beside the file and renamed over
    it, so a failure leaves the raw log as it was."""
    from asammdf import MDF  # the extra: only here

    path = Path(mf4_path)
    net = net or load_network()
    decoded = decode_log(path, net) if decoded is None else decoded
    tmp = path.with_suffix(".partial.mf4")  # asammdf adds .mf4 to a name without it
    mdf = MDF(str(path))
    try:
        for name, signals in _decoded_groups(decoded, net):
            mdf.append(signals, acq_name=name,
                       comment=f"{name} decoded with {Path(net.path).name}; master: "
                               "simulation time (s)")
        mdf.header.comment = ("antishuffle-hil run: CAN_DataFrame = the raw bus log on the "
                              "log's clock; one group per DBC message, physical values on "
                              "simulation time")
        mdf.save(str(tmp), overwrite=True, compression=2)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        mdf.close()
    os.replace(tmp, path)


def _decoded_groups(decoded: DecodedLog, net: Network) -> Iterable[tuple[str, list[Any]]]:
    from asammdf import Signal

    rows: dict[str, list[dict[str, Any]]] = {}
    for row in decoded.rows:
        if row["sim_time_s"] is not None:
            rows.setdefault(row["message"], []).append(row)
    for name, msg_rows in rows.items():
        message = net.db.get_message_by_name(name)
        times = np.array([r["sim_time_s"] for r in msg_rows], dtype=np.float64)
        signals = []
        for sig in message.signals:
            values = np.array([r[sig.name] for r in msg_rows], dtype=np.float64)
            conversion: dict[str, object] | None = None
            if sig.choices and set(values.tolist()) <= set(sig.choices):
                # an enumeration (not a number with a few named values, e.g. "not available"):
                # integer samples with the DBC's value table
                values = values.astype(np.int64)
                conversion = {f"val_{i}": int(v) for i, v in enumerate(sig.choices)}  # type: ignore[misc]
                conversion.update({f"text_{i}": str(t) for i, t in
                                   enumerate(sig.choices.values())})
            signals.append(Signal(values, times, name=sig.name, unit=sig.unit or "",
                                  comment=sig.comment or "", conversion=conversion))
        yield name, signals
