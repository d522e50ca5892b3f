"""`oih sweep PRESET`: run a preset's grid of trials into ROOT, locally or on Ray."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import typer

from cli.errors import UserError, choice, positive

BACKENDS = ("local", "ray")


def sweep(
    preset: str = typer.Argument(..., help="shipped preset (table-4-1, table-5-1, table-6-1, "
                                           "table-6-2, table-6-3, fig-6-2, ...) or a .yaml file"),
    out: Path = typer.Option(..., "--out", help="ROOT: one run directory per trial under it"),
    scale: str = typer.Option("mini", help="mini (minutes on a laptop) | full (the thesis' "
                                           "budgets)"),
    backend: str = typer.Option("local", help="local processes | ray"),
    address: str = typer.Option(None, help="ray: address of an existing cluster (default: "
                                           "start a local Ray instance)"),
    max_parallel: int = typer.Option(None, help="trials at a time (default: local cores / "
                                                "workers per trial; on Ray, as many as its "
                                                "CPUs hold)"),
    dry_run: bool = typer.Option(False, help="list the trials and their state, run nothing"),
) -> None:
    """Run every trial of a preset; complete trials are skipped, interrupted ones resumed.
    A failing trial is reported (log in ROOT/logs/) and the others go on."""
    from cli.sweeps.preset import load_preset
    from cli.sweeps.runner import default_parallel, workers_per_trial
    from cli.sweeps.trials import plan, trial_status

    choice(backend, BACKENDS, "backend")
    if address and backend != "ray":
        raise UserError("--address needs --backend ray")
    if max_parallel is not None:
        positive(max_parallel, "--max-parallel")
    spec = load_preset(preset, scale)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} exists and is not a folder")
    trials = plan(spec, out)
    states = {t.name: trial_status(t) for t in trials}
    # Ray schedules by each task's num_cpus, so by default every trial is handed to it
    parallel = max_parallel or (default_parallel(spec) if backend == "local"
                                else max(len(trials), 1))
    if dry_run:
        from cli.sweeps.runner import check_same_sweep

        try:
            check_same_sweep(out, spec, trials)
        except UserError as exc:
            typer.echo(f"warning: {exc}", err=True)
        typer.echo(f"{spec.name} at scale {spec.scale}: {len(trials)} trial(s) into {out} "
                   f"({spec.world}; {parallel} at a time on {backend})")
        for t in trials:
            typer.echo(f"  {states[t.name]:11s} {t.name}")
            for step in t.steps:
                typer.echo(f"      oih {' '.join(step.args)}")
        return
    _run(spec, trials, states, out, backend, address, parallel, workers_per_trial(spec))


def _run(spec, trials, states, out: Path, backend: str, address, parallel: int,
         cpus: int) -> None:
    from cli.sweeps.runner import Manifest, check_same_sweep, lock_root, run_local

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot create folder: {exc.strerror}") from None
    lock = lock_root(out)
    check_same_sweep(out, spec, trials)
    manifest = Manifest(out, spec, trials, backend)
    manifest.save()
    todo = [t for t in trials if states[t.name] != "complete"]
    skipped = len(trials) - len(todo)
    typer.echo(f"{spec.name} at scale {spec.scale}: {len(trials)} trial(s), {skipped} already "
               f"complete, {len(todo)} to run ({parallel} at a time, {backend})")
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    t0, done = time.time(), [0]
    # the bar shows on a terminal only; the lines are printed either way, unwrapped
    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("trials  {task.fields[running]}"), transient=True,
                   disable=not sys.stdout.isatty())
    task = bar.add_task(spec.name, total=len(todo), running="")
    running: set[str] = set()

    def say(line: str) -> None:
        bar.console.print(line, soft_wrap=True, markup=False, highlight=False)

    def report(event: str, res: dict) -> None:
        if event == "start":
            running.add(res["name"])
            bar.update(task, running=", ".join(sorted(running)))
            say(f"  start {res['name']}")
            return
        running.discard(res["name"])
        done[0] += 1
        bar.update(task, advance=1, running=", ".join(sorted(running)))
        line = f"  [{done[0]}/{len(todo)}] {res['status']:11s} {res['name']}"
        if res.get("wall_s") is not None:
            line += f"  ({res['wall_s']:.0f} s)"
        if res["status"] == "failed":
            line += f"  {res.get('error') or res.get('ray_error') or ''}  log: {res['log']}"
        if res["status"] == "busy":
            line += f"  (pid {res.get('pid')} of an earlier sweep still runs it)"
        say(line)

    try:
        with bar:
            if not todo:
                results = []
            elif backend == "ray":
                from cli.sweeps.ray_runner import run_ray

                results = run_ray(todo, out, parallel, cpus, manifest, report, address)
            else:
                results = run_local(todo, out, parallel, manifest, report)
    except KeyboardInterrupt:
        typer.echo(f"interrupted; run the same command again to finish the sweep in {out}",
                   err=True)
        raise
    finally:
        lock.close()
    bad = [r for r in results if r["status"] != "complete"]
    typer.echo(f"{len(results) - len(bad)} trial(s) completed, {skipped} skipped, "
               f"{len(bad)} not complete in {time.time() - t0:.0f} s; manifest "
               f"{out / 'sweep.json'}")
    if bad:
        typer.echo(f"error: {len(bad)} trial(s) did not complete: "
                   f"{', '.join(r['name'] + ' (' + r['status'] + ')' for r in bad)}", err=True)
        raise typer.Exit(1)
