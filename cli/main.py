"""Entry point of `oih`: mounts the command groups and turns user errors into one line.

Each group lives in one module of cli/ named like it: `oih nets` in cli/nets.py, `drive`
in cli/drive.py, `report` in cli/report.py, `bench` in cli/bench.py, `nav` in cli/nav.py,
and the single command `oih sweep` in cli/sweep.py (its runner in cli/sweeps/).
"""

from __future__ import annotations

import os
import sys

import typer
from typer.exceptions import TyperException

from cli import bench, drive, nav, nets, report, sweep

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="oih: optimistic, imaginative and harmonious RL on PyBullet houses "
                       "and SUMO roads.")
app.add_typer(nets.app, name="nets")
app.add_typer(drive.app, name="drive")
app.add_typer(report.app, name="report")
app.add_typer(bench.app, name="bench")
app.add_typer(nav.app, name="nav")
app.command("sweep")(sweep.sweep)

# Errors a user can cause. Anything else is a bug and keeps its traceback.
_USER_ERRORS = (ValueError, FileNotFoundError, FileExistsError, NotADirectoryError,
                IsADirectoryError, PermissionError)


def main() -> None:
    try:
        code = app(standalone_mode=False)
    except TyperException as exc:  # usage errors: bad option value, unknown option, ...
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        if message:  # empty when a group was called bare and has printed its help
            print(f"error: {' '.join(message.split())}", file=sys.stderr)
        sys.exit(getattr(exc, "exit_code", 2))
    except _USER_ERRORS as exc:
        if os.environ.get("OIH_DEBUG"):
            raise
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
