"""Running one trial: its `oih` commands one after another, output to the trial's log.

The same function runs in a thread of the local runner and inside a Ray task, so both
backends resume and report trials alike. Each command is its own process (`python -m
cli.main ...`, the interpreter running this code), as one libsumo simulation or training
run wants.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cli.sweeps.trials import Step, Trial, command_for


def _alive(pid: int, run_dir: str) -> bool:
    """Whether `pid` is still an oih process of this trial (a survivor of a killed sweep)."""
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return False
    return run_dir in cmdline


def busy_pid(trial: Trial, logs: Path) -> int | None:
    """The pid of a process of an earlier sweep still working on `trial`, if any."""
    try:
        pid = int((logs / f"{trial.name}.pid").read_text())
    except (OSError, ValueError):
        return None
    return pid if pid != os.getpid() and _alive(pid, trial.run_dir) else None


def _wait(proc: subprocess.Popen) -> int:
    """proc.wait() in short slices: Ray delivers a task's cancel as an exception that can
    only be raised while Python code runs, not inside one long blocking wait."""
    while True:
        try:
            return proc.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            continue


def trial_from(spec: dict[str, Any]) -> Trial:
    return Trial(spec["name"], spec["values"], [Step(**s) for s in spec["steps"]])


def run_trial(spec: dict[str, Any], logs: str, stop: Callable[[], bool] = lambda: False,
              on_start: Callable[[subprocess.Popen], None] = lambda p: None) -> dict[str, Any]:
    """Bring one trial to complete; returns {name, status, returncode, step, wall_s, ran}.

    status: complete | failed (a command exited non-zero; later steps are not run) |
    interrupted (stopped by the sweep) | busy (an earlier sweep's process still runs it).
    """
    trial = trial_from(spec) if isinstance(spec, dict) else spec
    logs_dir = Path(logs)
    logs_dir.mkdir(parents=True, exist_ok=True)
    log_file, pid_file = logs_dir / f"{trial.name}.log", logs_dir / f"{trial.name}.pid"
    result: dict[str, Any] = {"name": trial.name, "status": "complete", "returncode": 0,
                              "step": None, "ran": 0, "log": str(log_file)}
    if (pid := busy_pid(trial, logs_dir)) is not None:
        return {**result, "status": "busy", "pid": pid}
    t0, stopped = time.time(), False
    for step in trial.steps:
        args = command_for(step)
        if args is None:
            continue
        if stop():
            result.update(status="interrupted", step=step.kind)
            break
        Path(step.output).parent.mkdir(parents=True, exist_ok=True)
        with log_file.open("a") as log:
            log.write(f"\n$ oih {' '.join(args)}\n")
            log.flush()
            env = {**os.environ, "COLUMNS": "120"}
            proc = subprocess.Popen([sys.executable, "-m", "cli.sweeps.command", *args], stdout=log,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
            pid_file.write_text(str(proc.pid))
            on_start(proc)
            try:
                code = _wait(proc)
            except KeyboardInterrupt:  # a cancelled Ray task: let the command stop cleanly
                proc.send_signal(signal.SIGINT)
                code = proc.wait(timeout=120)
                stopped = True
            log.write(f"[exit {code}]\n")
        result["ran"] += 1
        if code != 0 or stopped:
            interrupted = stopped or stop() or code in (130, -2, -15)
            result.update(status="interrupted" if interrupted else "failed", returncode=code,
                          step=step.kind)
            break
    pid_file.unlink(missing_ok=True)
    result["wall_s"] = round(time.time() - t0, 1)
    return result


def last_error(log: str | Path) -> str:
    """The last `error:` line of a trial log (what the failing command said), if any."""
    try:
        lines = Path(log).read_text(errors="replace").splitlines()
    except OSError:
        return ""
    errors = [ln.strip() for ln in lines if ln.strip().startswith("error:")]
    return errors[-1] if errors else (lines[-2].strip() if len(lines) >= 2 else "")
