"""Children of the real-process tests start with SIGINT at its default action.

A suite started as a background job of a non-interactive shell (as CI may run it) has SIGINT
*ignored*, and an ignored disposition is inherited across exec: the child then honours it, as every
program does, and a test that sends it SIGINT sees it run to the end. ``preexec_fn=terminal_sigint``
gives the child the disposition of a terminal's foreground job.
"""

import signal


def terminal_sigint() -> None:
    """In the child before exec: SIGINT at its default action (as in a terminal's foreground job)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
