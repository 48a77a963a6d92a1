"""Where a generated page's numbers come from: the command, the date and the machine."""

from __future__ import annotations

import datetime
import os
import platform

__all__ = ["header", "machine"]


def machine() -> str:
    """The OS, the CPU model, the CPU count and Python's version."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            names = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return (f"{platform.system()} {platform.machine()}, {cpu}, {os.cpu_count()} CPUs, "
            f"Python {platform.python_version()}")


def header(title: str, command: str) -> list[str]:
    """A generated page's title and the line that says by what, when and where."""
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return [f"# {title}", "", f"Written by `{command}` on {now}; machine: {machine()}. "
            "Do not edit: rerun the command (`make docs`).", ""]
