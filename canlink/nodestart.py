"""Imported first by the nodes' ``__main__`` (``python -m ecu``, ``python -m plant``): a node
never writes MDF4, so it does not let python-can load asammdf.

python-can's ``can.io`` imports asammdf on ``import can`` whenever it is installed (for its
MF4 reader and writer; the ``mdf`` extra installs it): 0.5 s of start-up per process on this
VM. A ``None`` in ``sys.modules`` makes an import raise ImportError (the import system's
documented rule), which python-can takes as "not installed". Only when this process *is* a
node: imported anywhere else (a test, the harness) it does nothing.
"""

from __future__ import annotations

import sys

__all__ = ["NODE_MAINS"]

NODE_MAINS = ("ecu.__main__", "plant.__main__")

_spec = getattr(sys.modules.get("__main__"), "__spec__", None)
if _spec is not None and _spec.name in NODE_MAINS and "can" not in sys.modules:
    sys.modules.setdefault("asammdf", None)  # type: ignore[arg-type]
