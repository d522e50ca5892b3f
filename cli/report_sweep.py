"""`oih report table | curves | value-error | maps | html`: tables and figures of sweeps.

Each reads run directories only: sweep roots (`oih sweep --out ROOT`) or single run
directories, searched recursively. Registered on the `oih report` group by cli/main.py.
"""

from __future__ import annotations

from pathlib import Path

import typer

from cli.errors import UserError
from cli.report import app, probe_folder

THESIS_HELP = "thesis table beside ours (table-4-1, ..., fig-6-2), 'none', or from ROOT/sweep.json"
MAX_MAPS = 12  # trajectory maps on one page: the first run of each group, at most this many


def _out_file(out: Path | None, suffixes, what: str) -> None:
    if out is None:
        return
    if out.suffix.lower() not in suffixes:
        raise UserError(f"--out {out}: unknown {what} format {out.suffix or '(no suffix)'!r}; "
                        f"use {', '.join(suffixes)}")
    if not out.parent.is_dir():
        raise UserError(f"--out {out}: folder {out.parent} does not exist")
    probe_folder(out.parent, f"--out {out}")


def result_tables(found, thesis: str | None) -> list[tuple[str, object]]:
    """(world, ResultTable) for each world with evaluation runs, thesis columns added."""
    from reports.result_table import add_thesis, drive_result_table, nav_result_table

    thesis = found.thesis if thesis is None else (None if thesis == "none" else thesis)
    tables = []
    for world, build in (("drive", drive_result_table), ("nav", nav_result_table)):
        runs = found.table[world]
        if not runs:
            continue
        table = build(runs)
        if thesis:
            from reports.result_table import thesis_numbers

            data = thesis_numbers()
            if thesis not in data:
                raise UserError(f"unknown thesis table {thesis!r}; valid: {', '.join(data)}, "
                                "none")
            if data[thesis].get("world") == world:
                add_thesis(table, thesis)
        tables.append((world, table))
    return tables


@app.command("table")
def table(paths: list[Path] = typer.Argument(..., help="sweep roots or run directories"),
          out: Path = typer.Option(None, help="also write the table (.md, .csv, .tex, .html)"),
          thesis: str = typer.Option(None, help=THESIS_HELP)) -> None:
    """Tables of evaluation runs: mean ± std over seeds, best per column in bold, the
    thesis' numbers beside ours."""
    from reports.records import atomic_write_text
    from reports.result_table import TABLE_FORMATS
    from reports.runs import find_runs

    _out_file(out, TABLE_FORMATS, "table")
    tables = result_tables(find_runs(paths), thesis)
    if not tables:
        raise UserError("no evaluation runs (drive eval / nav eval / rollouts) found")
    typer.echo("\n".join(t.to_markdown() for _, t in tables), nl=False)
    if out is not None:
        sep = "\n" if out.suffix.lower() != ".csv" else ""
        atomic_write_text(out, sep.join(t.render(out.suffix) for _, t in tables))
        typer.echo(f"wrote {out}", err=True)


FIGURES = (".png", ".pdf", ".svg")


@app.command("curves")
def curves(paths: list[Path] = typer.Argument(..., help="sweep roots or training runs"),
           out: Path = typer.Option(Path("curves.png"), help="output image"),
           metric: str = typer.Option(None, help="progress.csv column (default: drive "
                                                 "episode_return, nav sr)")) -> None:
    """Training curves, mean ± std over seeds (thesis figure 6.2); drive and nav runs
    each give one figure (nav: OUT with a -nav suffix when both are present)."""
    from reports.runs import find_runs

    _out_file(out, FIGURES, "figure")
    for written in training_figures(find_runs(paths), out, metric):
        typer.echo(f"wrote {written}")


def training_figures(found, out: Path, metric: str | None = None) -> list[Path]:
    from reports.curves import plot_curves
    from reports.sweep_figures import nav_curves

    written = []
    if found.train["drive"]:
        written.append(plot_curves(found.train["drive"], out, metric or "episode_return"))
    if found.train["nav"]:
        nav_out = out if not written else out.with_name(f"{out.stem}-nav{out.suffix}")
        written.append(nav_curves(found.train["nav"], nav_out, metric or "sr"))
    if not written:
        raise UserError("no training runs found")
    return written


@app.command("value-error")
def value_error(paths: list[Path] = typer.Argument(..., help="sweep roots, run directories "
                                                             "or value_error.csv files"),
                out: Path = typer.Option(Path("value-error.png"), help="output image")) -> None:
    """Value-estimation error per time step, one line per method (thesis figure 4.3)."""
    from reports.sweep_figures import value_error_figure

    _out_file(out, FIGURES, "figure")
    files = [p for p in paths if p.is_file()]
    files += sorted(f for p in paths if p.is_dir() for f in p.rglob("value_error.csv"))
    if not files:
        raise UserError("no value_error.csv files found (written by oih nav value-error)")
    typer.echo(f"wrote {value_error_figure(files, out)}")


def drive_map(run_dir: Path, out: Path) -> Path:
    """Trajectory and crash map of a drive run's first episode (thesis figure 2.2)."""
    from reports.drive_tables import load_drive_run
    from reports.maps import plot_trajectories
    from sumo_nets import load_geometry

    run = load_drive_run(run_dir)
    geo = load_geometry(str(run.config.get("scenario")))
    return plot_trajectories(run, geo.lane_shapes, out, junctions=geo.junction_shapes,
                             spawn_xy=[s.xy for s in geo.slots],
                             destinations=geo.destination_xy)


def nav_map(run_dir: Path, out: Path) -> Path:
    """Top-down maps of a nav run's first episodes."""
    from navsim.generator import generate_scene
    from reports.sweep_figures import nav_topdown

    return nav_topdown(run_dir, out, generate_scene)


def map_runs(found) -> list[tuple[str, Path]]:
    """The runs that get a map: the first of each (scenario, method, emotion) or nav method."""
    from reports.sweep_figures import first_per_group

    drive = first_per_group(found.table["drive"], lambda r: (
        r.config.get("scenario"), r.config.get("method", r.config.get("policy")),
        r.config.get("emotion")))
    nav = first_per_group(found.table["nav"], lambda r: (
        r.config.get("method"), str((r.config.get("env") or {}).get("setup"))))
    return ([("drive", p) for p in drive] + [("nav", p) for p in nav])[:MAX_MAPS]


def _map_name(root_paths, run_dir: Path) -> str:
    for root in root_paths:
        try:
            rel = run_dir.resolve().relative_to(Path(root).resolve())
            return "map-" + ("-".join(rel.parts) or run_dir.name) + ".png"
        except ValueError:
            continue
    return f"map-{run_dir.name}.png"


@app.command("maps")
def maps(paths: list[Path] = typer.Argument(..., help="sweep roots or evaluation runs"),
         out: Path = typer.Option(..., help="folder for the images")) -> None:
    """Trajectory and crash maps (drive, thesis figure 2.2) and top-down episode maps (nav),
    one per method and emotion."""
    from reports.runs import find_runs

    if not out.is_dir():
        raise UserError(f"--out {out}: folder does not exist")
    for world, run_dir in map_runs(find_runs(paths)):
        image = out / _map_name(paths, run_dir)
        (drive_map if world == "drive" else nav_map)(run_dir, image)
        typer.echo(f"wrote {image}")


def _trials_html(root: Path) -> str:
    """The sweep's trials with status and wall time, from ROOT/sweep.json."""
    import pandas as pd

    from reports.runs import sweep_manifest

    manifest = sweep_manifest(root)
    rows = [{"trial": t.get("name"), "status": t.get("status"), "wall s": t.get("wall_s", ""),
             "error": t.get("error", "")} for t in manifest.get("trials", [])
            if isinstance(t, dict)]
    if not rows:
        return ""
    head = (f"<p class=\"meta\">preset {manifest.get('preset')} at scale "
            f"{manifest.get('scale')}, backend {manifest.get('backend')}</p>")
    return head + pd.DataFrame(rows).to_html(index=False, border=0, classes="results")


@app.command("html")
def html_page(root: Path = typer.Argument(..., help="a sweep root (or a folder of runs)"),
              out: Path = typer.Option(..., help="folder for index.html and its images"),
              thesis: str = typer.Option(None, help=THESIS_HELP)) -> None:
    """One static page with every table and figure of a sweep."""
    from reports.page import Section, write_page
    from reports.runs import find_runs

    found = find_runs([root])
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot create folder: {exc.strerror}") from None
    probe_folder(out, f"--out {out}")
    sections = [Section(f"Table: {w} evaluation runs", table_html=t.to_html())
                for w, t in result_tables(found, thesis)]
    trials = _trials_html(root)
    if trials:
        sections.append(Section("Trials", table_html=trials))

    def figure(heading: str, name: str, draw, caption: str) -> None:
        try:
            draw(out / name)
            sections.append(Section(heading, image=name, caption=caption))
        except (ValueError, OSError) as exc:
            sections.append(Section(heading, problem=f"not drawn: {exc}"))
            typer.echo(f"warning: {heading}: {exc}", err=True)

    if any(found.train.values()):
        written: list[Path] = []
        figure("Training curves", "curves.png",
               lambda p: written.extend(training_figures(found, p)),
               "mean ± std over seeds per method (thesis figure 6.2)")
        for extra in written[1:]:
            sections.append(Section("Training curves (nav)", image=extra.name,
                                    caption="training success rate, mean ± std over seeds"))
    if found.value_error:
        from reports.sweep_figures import value_error_figure

        figure("Value-estimation error per time step", "value-error.png",
               lambda p: value_error_figure(found.value_error, p),
               "mean L2 error per step ± spread over trajectories (thesis figure 4.3)")
    for world, run_dir in map_runs(found):
        rel = _map_name([root], run_dir)
        if world == "drive":
            figure(f"Trajectories and crashes: {run_dir.relative_to(root)}", rel,
                   lambda p, d=run_dir: drive_map(d, p),
                   "first episode; colour = decision step, red dots = crashes, orange "
                   "crosses = off-route (thesis figure 2.2)")
        else:
            figure(f"Navigation episodes: {run_dir.relative_to(root)}", rel,
                   lambda p, d=run_dir: nav_map(d, p),
                   "top-down: target outlined in red, start pose arrow (and the path where the "
                   "run records trajectories.csv)")
    n_runs = sum(map(len, found.table.values())) + sum(map(len, found.train.values()))
    meta = f"{n_runs} run directories under {root}"
    if found.thesis:
        meta += f"; preset maps to the thesis' {found.thesis}"
    page = write_page(out, f"oih sweep report: {root.name}", meta, sections)
    typer.echo(f"wrote {page} ({len(sections)} sections)")
