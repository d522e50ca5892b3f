"""`python -m cli.sweeps.command ARGS...`: runs `oih ARGS...` with SIGINT deliverable.

A child process inherits its parent's signal mask and ignored signals. Ray's workers
block SIGINT, and a shell's background job ignores it, so a trial's command started
there could never be stopped cleanly (marking its run directory interrupted); this
unblocks SIGINT and restores Python's KeyboardInterrupt before handing over to `oih`.
"""

from __future__ import annotations

import signal
import sys


def main() -> None:
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from cli.main import main as oih

    sys.argv = ["oih", *sys.argv[1:]]
    oih()


if __name__ == "__main__":
    main()
