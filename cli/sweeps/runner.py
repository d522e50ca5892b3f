"""Running a sweep: at most N trials at a time, locally or on Ray, with a manifest.

ROOT/sweep.json records the preset (resolved), the scale, the backend and every trial
with its commands, status, exit code and log file (ROOT/logs/<trial>.log); it is
rewritten after every change, atomically. A lock on ROOT/.sweep.lock keeps two sweeps
from writing one ROOT at the same time. A failing trial is recorded and the others go on.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import threading
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import asdict
from pathlib import Path
from typing import Any

from cli.errors import UserError
from cli.sweeps.execute import run_trial
from cli.sweeps.preset import Preset
from cli.sweeps.trials import Trial, describe, trial_status
from reports.records import atomic_write_text, utc_now

MANIFEST = "sweep.json"


def workers_per_trial(preset: Preset) -> int:
    """CPU cores one trial keeps busy: its --workers (0 means the learner's own process)."""
    try:
        return max(int(preset.train.get("workers", 1)), 1)
    except (TypeError, ValueError):
        return 1


def default_parallel(preset: Preset) -> int:
    return max((os.cpu_count() or 1) // workers_per_trial(preset), 1)


def read_manifest(root: Path) -> dict[str, Any]:
    try:
        data = json.loads((root / MANIFEST).read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def check_same_sweep(root: Path, preset: Preset, trials: list[Trial]) -> None:
    """Refuse a ROOT whose started trials were run with other commands (another preset,
    scale or budget): skipping them as complete would mix two experiments. Steps appended
    to a trial's (a new evaluation of the same trained policy) change none of what ran."""
    old = read_manifest(root)
    if not old:
        return
    if (old.get("preset"), old.get("scale")) != (preset.name, preset.scale):
        raise UserError(f"{root} holds the sweep {old.get('preset')} at scale "
                        f"{old.get('scale')}, not {preset.name} at scale {preset.scale}; "
                        "choose another --out")
    before = {t.get("name"): t.get("steps") for t in old.get("trials", [])
              if isinstance(t, dict)}
    for t in trials:
        ran = [s["args"] for s in before.get(t.name) or []]
        if t.name in before and trial_status(t) != "pending" and \
                [s.args for s in t.steps[:len(ran)]] != ran:
            raise UserError(f"trial {t.name} in {root} was run with other commands (the "
                            "preset changed); choose another --out or remove "
                            f"{root / t.name}")


class Manifest:
    """ROOT/sweep.json: what the sweep is and how each trial went."""

    def __init__(self, root: Path, preset: Preset, trials: list[Trial], backend: str):
        self.path = root / MANIFEST
        old = read_manifest(root)
        previous = {t["name"]: t for t in old.get("trials", []) if isinstance(t, dict)}
        self.data = {"preset": preset.name, "source": preset.source, "scale": preset.scale,
                     "world": preset.world, "thesis": preset.thesis,
                     "description": preset.description, "backend": backend,
                     "created": old.get("created", utc_now()), "updated": utc_now(),
                     "resolved": asdict(preset), "trials": []}
        for t in trials:
            entry = {**describe(t), "status": trial_status(t),
                     "log": str(root / "logs" / f"{t.name}.log")}
            for key in ("started", "ended", "returncode", "wall_s", "error"):
                if key in previous.get(t.name, {}):
                    entry[key] = previous[t.name][key]
            self.data["trials"].append(entry)
        self._lock = threading.Lock()

    def update(self, name: str, **fields: Any) -> None:
        with self._lock:
            for entry in self.data["trials"]:
                if entry["name"] == name:
                    entry.update(fields)
            self.data["updated"] = utc_now()
            atomic_write_text(self.path, json.dumps(self.data, indent=2, default=str))

    def save(self) -> None:
        self.update("")


def lock_root(root: Path):
    """Hold an exclusive lock on ROOT for this process's life (released if it dies)."""
    fh = (root / ".sweep.lock").open("w")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise UserError(f"another sweep is running on {root}; wait for it or stop it") \
            from None
    fh.write(str(os.getpid()))
    fh.flush()
    return fh


Report = Callable[[str, dict[str, Any]], None]


def interruptible() -> None:
    """`kill PID` stops a sweep as Ctrl-C does (KeyboardInterrupt in the main thread), and a
    sweep started in the background by a shell, where SIGINT is ignored and its commands
    would inherit that, catches SIGINT so that the commands start with the default."""

    def on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)  # after ray.init, which sets its own
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def run_local(todo: list[Trial], root: Path, max_parallel: int, manifest: Manifest,
              report: Report) -> list[dict[str, Any]]:
    """Trials in threads, each driving its own `oih` processes; Ctrl-C or SIGTERM stops
    the lot: running commands get SIGINT (they mark their run directories interrupted)."""
    stop = threading.Event()
    procs: set[subprocess.Popen] = set()
    logs = str(root / "logs")

    def one(trial: Trial) -> dict[str, Any]:
        manifest.update(trial.name, status="running", started=utc_now())
        report("start", {"name": trial.name})
        res = run_trial(describe(trial), logs, stop.is_set, procs.add)
        finish(manifest, res, report)  # here, so a trial's end is told before the next start
        return res

    results = []
    pool = ThreadPoolExecutor(max_workers=max_parallel)
    try:
        interruptible()
        pending = {pool.submit(one, t): t for t in todo}
        while pending:
            done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for fut in done:
                pending.pop(fut)
                results.append(fut.result())
    except KeyboardInterrupt:
        stop.set()
        for proc in list(procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        pool.shutdown(wait=True, cancel_futures=True)  # running trials record themselves
        raise
    finally:
        pool.shutdown(wait=False)
    return results


def finish(manifest: Manifest, res: dict[str, Any], report: Report) -> None:
    from cli.sweeps.execute import last_error

    fields = {"status": res["status"], "returncode": res["returncode"], "ended": utc_now(),
              "wall_s": res.get("wall_s")}
    if res["status"] == "failed":
        res["error"] = fields["error"] = last_error(res["log"])
    manifest.update(res["name"], **fields)
    report("end", res)
