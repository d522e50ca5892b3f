"""Finding run directories under sweep roots, and which thesis table a sweep maps to.

Everything comes from the files on disk: every folder with a run.json is a run; its
`world` and `command` say what it is. ROOT/sweep.json (written by `oih sweep`) names the
preset's thesis table or figure, if any.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from reports.records import RunDir, RunDirError

# Runs whose episodes make table rows (evaluations and reference-policy rollouts), and
# training runs, whose progress.csv makes curves.
TABLE_COMMANDS = {"drive": ("drive eval", "drive rollout"), "nav": ("nav eval", "nav rollout")}
TRAIN_COMMANDS = {"drive": "drive train", "nav": "nav train"}


@dataclass
class FoundRuns:
    """The run directories found, by world and role."""

    table: dict[str, list[Path]]
    """world -> runs whose episodes.csv gives table rows."""
    train: dict[str, list[Path]]
    """world -> training runs."""
    value_error: list[Path]
    """value_error.csv files (`oih nav value-error`) inside run directories."""
    thesis: str | None
    """The thesis table/figure id of the sweep(s), from ROOT/sweep.json."""

    def empty(self) -> bool:
        return not any(self.table.values()) and not any(self.train.values())


def _run_dirs(path: Path) -> Iterable[Path]:
    """Run directories in and under `path`; a sweep's in its trial order (the preset's)."""
    if (path / "run.json").is_file():
        yield path
    order = {t["name"]: i for i, t in enumerate(sweep_manifest(path).get("trials", []))
             if isinstance(t, dict) and "name" in t}
    found = [m.parent for m in path.rglob("run.json")
             if m.parent != path and not any(p.name.startswith(".") for p in m.parents)]
    yield from sorted(found, key=lambda d: (order.get(d.relative_to(path).parts[0], len(order)),
                                            str(d)))


def sweep_manifest(root: Path) -> dict:
    """ROOT/sweep.json as written by `oih sweep` ({} when there is none or it is unreadable)."""
    try:
        data = json.loads((Path(root) / "sweep.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def sweep_thesis(paths: Iterable[str | Path]) -> str | None:
    """The `thesis` id recorded in the sweep.json of the given roots (the first found)."""
    for p in paths:
        thesis = sweep_manifest(Path(p)).get("thesis")
        if thesis:
            return str(thesis)
    return None


def find_runs(paths: Iterable[str | Path]) -> FoundRuns:
    """Every run directory in or under `paths` (sweep roots or run directories)."""
    paths = [Path(p) for p in paths]
    table: dict[str, list[Path]] = {"drive": [], "nav": []}
    train: dict[str, list[Path]] = {"drive": [], "nav": []}
    errors, seen = [], set()
    for path in paths:
        if not path.is_dir():
            raise RunDirError(f"{path} is not a folder")
        for run_dir in _run_dirs(path):
            if run_dir.resolve() in seen:
                continue
            seen.add(run_dir.resolve())
            try:
                run = RunDir.open(run_dir)
            except RunDirError as exc:
                errors.append(str(exc))
                continue
            world, command = run.meta.get("world"), run.meta.get("command")
            if world in table and command in TABLE_COMMANDS[world]:
                if (run_dir / "episodes.csv").is_file():
                    table[world].append(run_dir)
            elif world in train and command == TRAIN_COMMANDS[world]:
                train[world].append(run_dir)
    value_error = sorted(f for p in paths for f in p.rglob("value_error.csv"))
    found = FoundRuns(table, train, value_error, sweep_thesis(paths))
    if found.empty():
        extra = f" ({errors[0]})" if errors else ""
        raise RunDirError(f"no run directories under {', '.join(map(str, paths))}{extra}")
    return found
