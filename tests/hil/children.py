"""How the tests start the CLI's processes that they stop with SIGINT, as Ctrl-C would."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """``preexec_fn`` for a child the test stops with SIGINT. A suite started in the
    background (``.ci/run &``) inherits SIGINT ignored, as POSIX shells do for background
    jobs, and Python keeps an ignored SIGINT ignored: give the child the default, as a
    terminal's Ctrl-C would find it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
