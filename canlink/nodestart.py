"""Imported first by the nodes' ``__main__`` (``python -m ecu``, ``python -m plant``), before
their heavy imports: a node dies with the process that started it from its first
milliseconds, and it does not let python-can load asammdf.

Dying with the harness: a node's imports take ~0.8 s (over 2 s on a loaded machine), and a
harness SIGKILLed in that time would leave it running until :class:`canlink.realtime.
ParentWatch` is reached. So the parent-death signal is armed here, while SIGTERM still has
its default action (the node ends with nothing written), and a parent already gone ends the
process at once (exit status 1).

No asammdf: python-can's ``can.io`` imports asammdf on ``import can`` whenever it is
installed (for its MF4 reader and writer; the ``mdf`` extra installs it): 0.5 s of start-up
per process on this VM. A ``None`` in ``sys.modules`` makes an import raise ImportError (the
import system's documented rule), which python-can takes as "not installed". A node never
writes MDF4.

Both only when this process *is* a node: imported anywhere else (a test, the harness) it
does nothing.
"""

from __future__ import annotations

import os
import sys

from canlink.realtime import die_with_parent

__all__ = ["NODE_MAINS"]

NODE_MAINS = ("ecu.__main__", "plant.__main__")

_spec = getattr(sys.modules.get("__main__"), "__spec__", None)
if _spec is not None and _spec.name in NODE_MAINS:
    if die_with_parent() != os.getppid():
        sys.exit(1)  # started by a process that is already gone
    if "can" not in sys.modules:
        sys.modules.setdefault("asammdf", None)  # type: ignore[arg-type]
