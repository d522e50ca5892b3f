"""The run directory: the one contract between training, evaluation and reports.

Layout::

    RUN_DIR/run.json         config, seed, world, versions, git commit, status, timestamps
    RUN_DIR/episodes.csv     one row per agent-episode (drive) or per episode (nav)
    RUN_DIR/progress.csv     one row per training update
    RUN_DIR/trajectories.csv drive only: sampled positions per agent (for trajectory maps)
    RUN_DIR/checkpoints/     latest.pt, best.pt (atomic writes)
    RUN_DIR/tb/              TensorBoard events

Rows are appended as soon as an episode ends, so an interrupted run keeps what it did; a
checkpoint stores `RunDir.marks` (what the records held), and a resume cuts the records
back to them (`RunDir.cut_back`), so a crash after the checkpoint leaves no rows twice.

The module holds `RunDir` and `RunDirError`, `atomic_write` / `atomic_write_text` (the one
temp-file-and-rename write of the project, also used by checkpoints, caches and networks),
`cache_root` (the one cache folder of both worlds), `check_suffix` (the one check of an
output's format), `utc_now` (the timestamps of run.json
and sweep manifests), `package_versions` and `git_commit`.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

STATUSES = ("running", "complete", "failed", "interrupted")
TABLES = ("episodes.csv", "progress.csv", "trajectories.csv")
_VERSIONED = ("oih", "torch", "libsumo", "eclipse-sumo", "sumolib", "pybullet", "gymnasium",
              "pettingzoo", "numpy", "pandas")


class RunDirError(ValueError):
    """A path that is not a usable run directory (missing, corrupt, or complete)."""


def cache_root() -> Path:
    """Where oih keeps what it builds once and reuses: road networks (``nets/``), the house
    world's caches, encoder and prior (``nav/``). ``$OIH_CACHE``, else
    ``$XDG_CACHE_HOME/oih``, else ``~/.cache/oih``."""
    root = os.environ.get("OIH_CACHE") or (
        Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "oih")
    return Path(root)


def check_suffix(path: Path, suffixes: Sequence[str], what: str, *, label: str | None = None,
                 error: type[ValueError] = ValueError) -> None:
    """Refuse a file name whose suffix is not one of `suffixes` (`what`: table, figure, ...):
    the one check of an output's format, for the CLI before any work and for the writers.
    `label` names the file in the message (default: the path)."""
    if path.suffix.lower() not in suffixes:
        raise error(f"{label or path}: unknown {what} format {path.suffix or '(no suffix)'!r}; "
                    f"use {', '.join(suffixes)}")


def utc_now() -> str:
    """Now in UTC to the second (ISO 8601): the timestamps of run.json and sweep.json."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def package_versions() -> dict[str, str]:
    out = {}
    for name in _VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> None:
    """Make `path` the file that `write(tmp)` writes to `tmp`, all at once: readers and a
    crash see the old file or the new one, never half a file.

    `tmp` is ``.NAME.tmp`` in a fresh hidden folder beside `path` (same file system, so the
    rename is atomic). The folder keeps concurrent writers of one path apart; the fixed
    name keeps the bytes of writers that record their file's name (torch.save names its
    archive after it) the same for the same content, e.g. the encoder whose sha1 is its
    fingerprint. `write` must create `tmp` itself; numpy's savers append .npy/.npz to such
    a name, so give them an open file. On any error the temp folder is removed and the old
    `path` stays.
    """
    path = Path(path)
    folder = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    try:
        tmp = folder / f".{path.name}.tmp"
        write(tmp)
        os.replace(tmp, path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def atomic_write_text(path: str | Path, text: str, *, newline: str | None = None) -> None:
    """`atomic_write` of a text; `newline` as for `open` ("" writes line ends unchanged)."""
    atomic_write(path, lambda tmp: tmp.write_text(text, newline=newline))


def _count_rows(file: Path) -> int:
    """Data rows of a CSV (0 when it is missing); a torn last row counts as a row."""
    if not file.is_file():
        return 0
    with file.open(newline="") as fh:
        return max(sum(1 for _ in csv.reader(fh)) - 1, 0)


def _head(file: Path, rows: int) -> str:
    """The header and the first `rows` rows of a CSV, exactly as written (line ends and
    quoting unchanged): csv.reader pulls one line at a time, so the lines it has pulled
    after each record are that record's."""
    taken: list[str] = []

    def lines(fh):
        for line in fh:
            taken.append(line)
            yield line

    with file.open(newline="") as fh:
        reader = csv.reader(lines(fh))
        for _ in range(rows + 1):
            if next(reader, None) is None:
                break
    return "".join(taken)


class RunDir:
    """A run directory on disk. Create with `RunDir.create`, read with `RunDir.open`."""

    def __init__(self, path: Path, meta: dict[str, Any]):
        self.path = Path(path)
        self.meta = meta
        self._rows: dict[str, int] = {}  # data rows per table, once counted (see `rows`)

    # ---- construction -------------------------------------------------------------
    @classmethod
    def create(cls, path: str | Path, *, world: str, command: str, config: Mapping[str, Any],
               seed: int, force: bool = False) -> RunDir:
        """Start a fresh run in `path`. Refuses to replace a complete run unless `force`."""
        path = Path(path)
        meta_file = path / "run.json"
        if meta_file.exists():
            try:
                old = json.loads(meta_file.read_text())
            except (OSError, json.JSONDecodeError):
                old = {}
            if old.get("status") == "complete" and not force:
                raise RunDirError(f"{path} holds a complete run; pass --force to overwrite it")
        if path.exists() and not path.is_dir():
            raise RunDirError(f"{path} exists and is not a folder")
        if path.is_dir() and not meta_file.exists() and any(path.iterdir()):
            # never delete or mix with files that are not ours
            raise RunDirError(f"{path} is a non-empty folder that is not a run directory; "
                              f"choose a new or empty folder")
        try:
            path.mkdir(parents=True, exist_ok=True)
            probe = path / ".write-test"
            probe.write_text("")
            probe.unlink()
        except OSError as exc:
            raise RunDirError(f"cannot write to output folder {path}: {exc.strerror}") from None
        for name in TABLES:
            (path / name).unlink(missing_ok=True)
        meta = {
            "world": world,
            "command": command,
            "seed": int(seed),
            "config": dict(config),
            "versions": package_versions(),
            "git_commit": git_commit(),
            "status": "running",
            "created": utc_now(),
            "updated": utc_now(),
        }
        run = cls(path, meta)
        run._save_meta()
        return run

    @classmethod
    def open(cls, path: str | Path) -> RunDir:
        path = Path(path)
        meta_file = path / "run.json"
        if not path.is_dir():
            raise RunDirError(f"{path} is not a run directory (no such folder)")
        if not meta_file.is_file():
            raise RunDirError(f"{path} is not a run directory (no run.json)")
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise RunDirError(f"{meta_file} is corrupt: {exc}") from None
        if not isinstance(meta, dict) or meta.get("status") not in STATUSES:
            raise RunDirError(f"{meta_file} is corrupt: no valid status")
        return cls(path, meta)

    # ---- metadata -----------------------------------------------------------------
    @property
    def status(self) -> str:
        return self.meta["status"]

    @property
    def config(self) -> dict[str, Any]:
        return self.meta.get("config", {})

    def set_status(self, status: str, **extra: Any) -> None:
        if status not in STATUSES:
            raise ValueError(f"unknown status {status!r}; valid: {', '.join(STATUSES)}")
        self.meta["status"] = status
        self.meta["updated"] = utc_now()
        self.meta.update(extra)
        self._save_meta()

    @contextmanager
    def tracking(self):
        """Mark the run complete when the block ends, interrupted on Ctrl-C, failed otherwise."""
        try:
            yield self
        except KeyboardInterrupt:
            self.set_status("interrupted")
            raise
        except BaseException:
            self.set_status("failed")
            raise
        self.set_status("complete")

    def _save_meta(self) -> None:
        atomic_write_text(self.path / "run.json", json.dumps(self.meta, indent=2, default=str))

    # ---- tables -------------------------------------------------------------------
    def append_rows(self, name: str, rows: Iterable[Mapping[str, Any]]) -> int:
        """Append rows to `name` (a CSV in the run dir), writing the header once."""
        rows = list(rows)
        if not rows:
            return 0
        file = self.path / name
        before = self.rows(name)
        fields = list(rows[0].keys())
        new = not file.exists() or file.stat().st_size == 0
        if not new:
            with file.open(newline="") as fh:
                header = next(csv.reader(fh), fields)
            if header != fields:
                raise RunDirError(f"{file} has columns {header}, cannot append {fields}")
        with file.open("a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=fields)
            if new:
                writer.writeheader()
            writer.writerows(rows)
        self._rows[name] = before + len(rows)
        return len(rows)

    def rows(self, name: str) -> int:
        """Data rows of table `name` (0 when it is missing): counted on disk the first time,
        then kept up to date by `append_rows`, so a checkpoint's `marks` cost nothing."""
        if name not in self._rows:
            self._rows[name] = _count_rows(self.path / name)
        return self._rows[name]

    # ---- crash-true records -------------------------------------------------------
    def marks(self, tb_step: int) -> dict[str, Any]:
        """What the records hold now: data rows per table and the last TensorBoard step.

        A checkpoint stores them (its ``records``) so that a resume can cut the records
        back to what the checkpoint saw (`cut_back`): rows a crashed run appended after it
        would otherwise be written again by the resumed run.
        """
        return {"rows": {name: self.rows(name) for name in TABLES}, "tb_step": int(tb_step)}

    def marks_by_column(self, limits: Mapping[str, tuple[str, float]],
                        tb_step: int) -> dict[str, Any]:
        """`marks` for a checkpoint written before checkpoints stored them, from its counters.

        `limits` maps a table to (column, limit): the table keeps its leading rows whose
        column is at most the limit (rows are appended in counter order, so those are the
        rows the checkpoint saw; the first larger or unreadable value ends them). A table
        without that column, or not in `limits`, keeps all its rows: records that cannot be
        judged are not deleted.
        """
        rows = {}
        for name, (column, limit) in limits.items():
            file = self.path / name
            if not file.is_file():
                continue
            with file.open(newline="") as fh:
                reader = csv.DictReader(fh)
                if column not in (reader.fieldnames or ()):
                    continue
                kept = 0
                for row in reader:
                    try:
                        if not float(row[column]) <= limit:
                            break
                    except (TypeError, ValueError):
                        break
                    kept += 1
            rows[name] = kept
        return {"rows": rows, "tb_step": int(tb_step)}

    def cut_back(self, marks: Mapping[str, Any]) -> int:
        """Cut every table in `marks` back to the rows it had then; returns the TensorBoard
        ``purge_step`` (the first step after the marks) to open the writer with, so that
        TensorBoard also drops the events logged after them.

        Each table is replaced atomically by its first rows (a table that had none is
        removed), so a crash during the cut loses nothing the checkpoint saw, and cutting
        again is a no-op: a resume that itself crashes is resumed the same way. A table
        with fewer rows than `marks` is left as it is.
        """
        for name, keep in marks.get("rows", {}).items():
            file, keep = self.path / name, int(keep)
            if _count_rows(file) <= keep:
                self._rows.pop(name, None)
                continue
            if keep == 0:
                file.unlink()
            else:
                atomic_write_text(file, _head(file, keep), newline="")
            self._rows[name] = keep
        return int(marks.get("tb_step", 0)) + 1

    def read_table(self, name: str):
        import pandas as pd

        file = self.path / name
        if not file.is_file() or file.stat().st_size == 0:
            raise RunDirError(f"{self.path} has no {name}")
        try:
            return pd.read_csv(file)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise RunDirError(f"{file} is corrupt: {exc}") from None
