"""The run directory: the one contract between training, evaluation and reports.

Layout (DESIGN "Run directory")::

    RUN_DIR/run.json         config, seed, world, versions, git commit, status, timestamps
    RUN_DIR/episodes.csv     one row per agent-episode (drive) or per episode (nav)
    RUN_DIR/progress.csv     one row per training update
    RUN_DIR/trajectories.csv drive only: sampled positions per agent (for trajectory maps)
    RUN_DIR/checkpoints/     latest.pt, best.pt (atomic writes)
    RUN_DIR/tb/              TensorBoard events

Rows are appended as soon as an episode ends, so an interrupted run keeps what it did.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import os
import subprocess
import tempfile
from collections.abc import Iterable, Mapping
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

STATUSES = ("running", "complete", "failed", "interrupted")
_VERSIONED = ("oih", "torch", "libsumo", "eclipse-sumo", "sumolib", "pybullet", "gymnasium",
              "pettingzoo", "numpy", "pandas")


class RunDirError(ValueError):
    """A path that is not a usable run directory (missing, corrupt, or complete)."""


def _now() -> str:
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


def atomic_write_text(path: Path, text: str) -> None:
    """Write via a temp file and rename, so readers never see half a file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class RunDir:
    """A run directory on disk. Create with `RunDir.create`, read with `RunDir.open`."""

    def __init__(self, path: Path, meta: dict[str, Any]):
        self.path = Path(path)
        self.meta = meta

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
        for name in ("episodes.csv", "progress.csv", "trajectories.csv"):
            (path / name).unlink(missing_ok=True)
        meta = {
            "world": world,
            "command": command,
            "seed": int(seed),
            "config": dict(config),
            "versions": package_versions(),
            "git_commit": git_commit(),
            "status": "running",
            "created": _now(),
            "updated": _now(),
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
        self.meta["updated"] = _now()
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
        return len(rows)

    def read_table(self, name: str):
        import pandas as pd

        file = self.path / name
        if not file.is_file() or file.stat().st_size == 0:
            raise RunDirError(f"{self.path} has no {name}")
        try:
            return pd.read_csv(file)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise RunDirError(f"{file} is corrupt: {exc}") from None
