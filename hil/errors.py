"""The harness's exception hierarchy: callers catch :class:`HilError`; the CLI turns it into one
line on stderr and exit status 2."""

from __future__ import annotations

__all__ = ["HilError", "UsageError"]


class HilError(Exception):
    """Base of every error the harness reports to a user."""


class UsageError(HilError):
    """A command-line value is not what is expected."""
