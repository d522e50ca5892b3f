"""User-caused errors: one clear line and a non-zero exit, never a traceback.

- `UserError`: bad input a user can fix; `cli.main` prints it as one `error:` line.
- `choice`, `positive`, `non_negative`, `int_list`: checks of option values.
- `out_file`, `probe_folder`, `writable_folder`: checks of an output file or folder,
  before any work is done.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from reports.records import check_suffix


class UserError(ValueError):
    """Bad input a user can fix (unknown name, bad number, unusable path)."""


def choice(value: str, valid: Iterable[str], what: str) -> str:
    valid = list(valid)
    if value not in valid:
        raise UserError(f"unknown {what} {value!r}; valid choices: {', '.join(valid)}")
    return value


def positive(value: int | float, what: str) -> int | float:
    if value is None or value <= 0:
        raise UserError(f"{what} must be a positive number, got {value}")
    return value


def non_negative(value: int | float, what: str) -> int | float:
    if value is None or value < 0:
        raise UserError(f"{what} must be zero or positive, got {value}")
    return value


def int_list(text: str, what: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{what} must be a comma-separated list of integers, got {text!r}") \
            from None
    if not values:
        raise UserError(f"{what} is empty")
    for v in values:
        positive(v, what)
    return values


def probe_folder(folder: Path, what: str) -> None:
    """Refuse a folder that cannot be written, before any work (and without leaving files)."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise UserError(f"{what}: cannot write to {folder}: {exc.strerror}") from None


def out_file(out: Path | None, suffixes: Sequence[str] | None, what: str) -> Path | None:
    """Refuse an --out whose suffix is not one of `suffixes` (`what`: table, figure, ...;
    None: any), that is a folder, or whose folder is missing or not writable; None (no
    --out) passes. Returns `out`."""
    if out is None:
        return None
    out = Path(out)
    if suffixes is not None:
        check_suffix(out, suffixes, what, label=f"--out {out}", error=UserError)
    if out.is_dir():
        raise UserError(f"cannot write --out {out}: it is a folder")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"cannot write --out {out}: folder {parent} does not exist")
    probe_folder(parent, f"--out {out}")
    return out


def writable_folder(folder: Path) -> Path:
    """Create `folder` if needed and refuse it when it cannot be written (one line)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise UserError(f"cannot write to {folder}: {exc.strerror}") from None
    return folder
