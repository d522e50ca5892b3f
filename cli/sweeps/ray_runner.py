"""The Ray backend: each trial is a Ray task (num_cpus = the trial's workers) whose worker
process runs the same `run_trial` as the local backend, so trial commands, logs and
resuming are identical. ROOT must be a folder every Ray node sees (a shared file system
on a cluster); locally it is just the folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cli.errors import UserError
from cli.sweeps.runner import Manifest, Report, finish, interruptible, utc_now
from cli.sweeps.trials import Trial, describe

# A local Ray instance started for a sweep keeps its object store small: trials exchange
# only small result dicts, everything else goes to the run directories.
LOCAL_OBJECT_STORE_BYTES = 80 * 1024 * 1024


def _trial_task(spec: dict[str, Any], logs: str) -> dict[str, Any]:
    from cli.sweeps.execute import run_trial

    return run_trial(spec, logs)


def init_ray(address: str | None, num_cpus: int | None = None) -> None:
    """Connect to the cluster at `address`, else start a local Ray instance."""
    try:
        import ray
    except ImportError:
        raise UserError("--backend ray needs the ray package (pip install ray)") from None
    if ray.is_initialized():
        return
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "configure_logging": False}
    if address:
        kwargs["address"] = address
    else:
        kwargs.update(num_cpus=num_cpus, object_store_memory=LOCAL_OBJECT_STORE_BYTES)
    try:
        ray.init(**kwargs)
    except ConnectionError as exc:
        raise UserError(f"cannot connect to Ray at {address}: {exc}") from None


def run_ray(todo: list[Trial], root: Path, max_parallel: int, cpus: int, manifest: Manifest,
            report: Report, address: str | None) -> list[dict[str, Any]]:
    """At most `max_parallel` trial tasks in flight; results recorded as they arrive."""
    import ray

    interruptible()  # before ray.init too: the workers it starts inherit SIGINT's disposition
    init_ray(address)
    interruptible()  # ray.init sets a SIGTERM handler of its own
    task = ray.remote(num_cpus=cpus, max_retries=0)(_trial_task)
    logs = str(root / "logs")
    queue, running, results = list(todo), {}, []
    try:
        while queue or running:
            while queue and len(running) < max_parallel:
                trial = queue.pop(0)
                manifest.update(trial.name, status="running", started=utc_now())
                report("start", {"name": trial.name})
                running[task.remote(describe(trial), logs)] = trial
            done, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
            for ref in done:
                trial = running.pop(ref)
                try:
                    res = ray.get(ref)
                except ray.exceptions.RayError as exc:  # the worker died, not the command
                    res = {"name": trial.name, "status": "failed", "returncode": None,
                           "step": None, "log": str(root / "logs" / f"{trial.name}.log"),
                           "ray_error": str(exc).splitlines()[0]}
                results.append(res)
                finish(manifest, res, report)
    except KeyboardInterrupt:
        # a plain cancel raises KeyboardInterrupt in the task, which stops its command with
        # SIGINT (run directory marked interrupted); wait a little for that before leaving
        for ref in running:
            ray.cancel(ref)
        ray.wait(list(running), num_returns=len(running), timeout=60)
        for trial in running.values():
            manifest.update(trial.name, status="interrupted", ended=utc_now())
        raise
    return results
