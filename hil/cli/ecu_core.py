"""``--ecu-core python|c``: which ECU core the command's runs step (:mod:`ecu.cores`), in this
process and every one it starts (``ANTISHUFFLE_ECU_CORE``)."""

from __future__ import annotations

import argparse
import os

from ecu.cores import CORES, ENV_VAR, core_choice
from hil.errors import UsageError

__all__ = ["add_argument", "apply"]


def add_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ecu-core", choices=CORES,
                   help="the ECU core: python (the specification, default) or c (its C "
                        "twin); default ANTISHUFFLE_ECU_CORE")


def apply(args: argparse.Namespace) -> None:
    """Check the chosen core is there, and hand the choice to every child process."""
    choice = getattr(args, "ecu_core", None)
    try:
        core_choice(choice)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if choice:
        os.environ[ENV_VAR] = choice
