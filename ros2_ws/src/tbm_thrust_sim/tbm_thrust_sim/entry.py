"""The ``tbm-sim`` console script: signals are handled from its first line on.

Importing the CLI (numpy, numba, the bag writer) takes a second or two; a Ctrl-C or SIGTERM
in that time, or while the arguments are parsed and validated, ends ``tbm-sim`` like one
during a run: one line ``tbm-sim: interrupted``, exit status 130 (README), no traceback.
Only the standard library and :mod:`tbm_thrust_sim.bags.interrupts` are imported before the
handlers are in place.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tbm-sim``: :func:`tbm_thrust_sim.cli.main` with the signals handled
    from the start."""
    from tbm_thrust_sim.bags import interrupts
    interrupts.install()  # SIGINT and SIGTERM: KeyboardInterrupt (SIGTERM's default is 143)
    try:
        from tbm_thrust_sim import cli
        status = cli.main(argv)
    except KeyboardInterrupt:
        interrupts.ignore()  # one interrupt is enough: a second must not cut the line short
        print('tbm-sim: interrupted', file=sys.stderr)
        return 130
    # the command is done and its result written: a signal in the last milliseconds (the
    # interpreter's shutdown resets the handlers to the default, which would kill it with
    # -SIGINT/-SIGTERM) stops nothing, and the status stays the command's
    interrupts.ignore()
    return status


if __name__ == '__main__':
    sys.exit(main())
