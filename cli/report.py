"""`oih report drive | crashes | nav | table | curves | value-error | maps | html`: tables
and figures from run directories.

`drive` and `nav` take run directories; the others take sweep roots (`oih sweep --out ROOT`)
or run directories, searched recursively. Each command checks its options and calls
reports/ (drive_tables, nav_tables, page, curves, maps), which does the work.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from cli.errors import UserError, choice, out_file, writable_folder

if TYPE_CHECKING:  # reports/ imports pandas; the commands import it when they run
    from reports.runs import EpisodeRun

app = typer.Typer(no_args_is_help=True, help="Tables and figures from run directories.")

TABLE_SUFFIXES = (".md", ".csv")  # of `report drive` and `report nav`
THESIS_HELP = "thesis table beside ours (table-4-1, ..., fig-6-2), 'none', or from ROOT/sweep.json"


def _warn_unfinished(runs: Iterable[EpisodeRun]) -> None:
    for run in runs:
        if run.status != "complete":
            typer.echo(f"warning: {run.path} is {run.status}; its episodes so far are "
                       "included", err=True)


def _write(out: Path, text: str) -> None:
    from reports.records import atomic_write_text

    atomic_write_text(out, text)
    typer.echo(f"wrote {out}", err=True)


@app.command("drive")
def drive(run_dirs: list[Path] = typer.Argument(..., help="drive run directories"),
          out: Path | None = typer.Option(None, help="also write the table (.md or .csv)"),
          ) -> None:
    """Driving table: one row per (scenario, method, emotion, env settings), mean ± 95 %
    t-interval over runs."""
    from reports.drive_tables import (
        drive_summary,
        format_summary,
        summary_note,
        summary_to_csv,
        to_markdown,
    )
    from reports.runs import load_drive_run

    out_file(out, TABLE_SUFFIXES, "table")
    runs = [load_drive_run(p) for p in run_dirs]
    _warn_unfinished(runs)
    summary = drive_summary(runs)
    markdown = to_markdown(format_summary(summary), summary_note(summary))
    typer.echo(markdown, nl=False)
    if out is not None:
        _write(out, summary_to_csv(summary) if out.suffix.lower() == ".csv" else markdown)


@app.command("crashes")
def crashes(run_dirs: list[Path] = typer.Argument(..., help="drive evaluation run directories"),
            out: Path | None = typer.Option(None, help="also write the table (.md or .csv)"),
            ) -> None:
    """Where agents crash: crash rate per SUMO collision type (junction, rear-end, side) and
    the metres driven at the crash, mean ± 95 % t-interval over runs."""
    from reports.crashes import crash_csv, crash_table
    from reports.drive_tables import to_markdown
    from reports.runs import load_drive_run

    out_file(out, TABLE_SUFFIXES, "table")
    runs = [load_drive_run(p) for p in run_dirs]
    _warn_unfinished(runs)
    numbers, display, note = crash_table(runs)
    markdown = to_markdown(display, note)
    typer.echo(markdown, nl=False)
    if out is not None:
        _write(out, crash_csv(numbers) if out.suffix.lower() == ".csv" else markdown)


@app.command("nav")
def nav(run_dirs: list[Path] = typer.Argument(..., help="nav run directories"),
        out: Path | None = typer.Option(None, help="also write both tables (.md or .csv)"),
        ) -> None:
    """Nav tables: SPL, SR, SPL>5, SR>5 (mean ± std over runs) and per-room SPL / SR."""
    from reports.nav_tables import nav_csv, nav_markdown, nav_tables
    from reports.runs import load_nav_run

    out_file(out, TABLE_SUFFIXES, "table")
    runs = [load_nav_run(p) for p in run_dirs]
    _warn_unfinished(runs)
    summary, rooms = nav_tables(runs)
    markdown = nav_markdown(summary, rooms)
    typer.echo(markdown, nl=False)
    if out is not None:
        _write(out, nav_csv(summary, rooms) if out.suffix.lower() == ".csv" else markdown)


@app.command("table")
def table(paths: list[Path] = typer.Argument(..., help="sweep roots or run directories"),
          out: Path = typer.Option(None, help="also write the table (.md, .csv, .tex, .html)"),
          thesis: str = typer.Option(None, help=THESIS_HELP)) -> None:
    """Tables of evaluation runs: mean ± 95 % t-interval over seeds, best per column in bold,
    the thesis' numbers beside ours and whether its orderings hold here."""
    from reports.page import result_tables, tables_text
    from reports.result_table import TABLE_FORMATS
    from reports.runs import find_runs

    out_file(out, TABLE_FORMATS, "table")
    tables = result_tables(find_runs(paths), thesis)
    if not tables:
        raise UserError("no evaluation runs (drive eval / nav eval / rollouts) found")
    typer.echo(tables_text(tables, ".md"), nl=False)
    if out is not None:
        _write(out, tables_text(tables, out.suffix))


@app.command("curves")
def curves(paths: list[Path] = typer.Argument(..., help="sweep roots or training runs"),
           out: Path = typer.Option(Path("curves.png"), help="output image"),
           metric: str = typer.Option(None, help="progress.csv column (default: drive "
                                                 "episode_return, nav sr; nav val_sr: the "
                                                 "validation SR)"),
           x: str = typer.Option("episodes", help="nav: the x axis, episodes | frames "
                                                  "(drive: agent-steps)")) -> None:
    """Training curves, mean ± std over seeds (thesis figure 6.2); drive and nav runs
    each give one figure (nav: OUT with a -nav suffix when both are present)."""
    from reports.curves import NAV_X, training_figures
    from reports.maps import FIGURE_SUFFIXES
    from reports.runs import find_runs

    choice(x, list(NAV_X), "x axis")
    out_file(out, FIGURE_SUFFIXES, "figure")
    for written in training_figures(find_runs(paths), out, metric, x).values():
        typer.echo(f"wrote {written}")


@app.command("value-error")
def value_error(paths: list[Path] = typer.Argument(..., help="sweep roots, run directories "
                                                             "or value_error.csv files"),
                out: Path = typer.Option(Path("value-error.png"), help="output image")) -> None:
    """Value-estimation error per time step, one line per method (thesis figure 4.3)."""
    from reports.curves import value_error_figure
    from reports.maps import FIGURE_SUFFIXES
    from reports.runs import value_error_files

    out_file(out, FIGURE_SUFFIXES, "figure")
    files = value_error_files(paths)
    if not files:
        raise UserError("no value_error.csv files found (written by oih nav value-error)")
    typer.echo(f"wrote {value_error_figure(files, out)}")
    from reports.claims import value_error_frame, value_error_lines

    for line in value_error_lines(value_error_frame(files)):
        typer.echo(line)


def _draw_map(world: str, run_dir: Path, out: Path) -> Path:
    """A run's map, with the world it needs: SUMO geometry (drive, thesis figure 2.2: the
    first episode's trajectories and crashes) or generated scenes (nav: first episodes)."""
    if world == "drive":
        from cli.drive import draw_drive_map

        return draw_drive_map(run_dir, out)
    from navsim.generator import generate_scene
    from reports.maps import nav_topdown

    return nav_topdown(run_dir, out, generate_scene)


@app.command("maps")
def maps(paths: list[Path] = typer.Argument(..., help="sweep roots or evaluation runs"),
         out: Path = typer.Option(..., help="folder for the images")) -> None:
    """Trajectory and crash maps (drive, thesis figure 2.2) and top-down episode maps (nav),
    one per method and emotion."""
    from reports.maps import map_name, map_runs
    from reports.runs import find_runs

    if not out.is_dir():
        raise UserError(f"--out {out}: folder does not exist")
    for world, run_dir in map_runs(find_runs(paths)):
        image = out / map_name(paths, run_dir)
        _draw_map(world, run_dir, image)
        typer.echo(f"wrote {image}")


@app.command("html")
def html_page(root: Path = typer.Argument(..., help="a sweep root (or a folder of runs)"),
              out: Path = typer.Option(..., help="folder for index.html and its images"),
              thesis: str = typer.Option(None, help=THESIS_HELP)) -> None:
    """One static page with every table and figure of a sweep."""
    from reports.page import sweep_page
    from reports.runs import find_runs

    found = find_runs([root])
    writable_folder(out)
    page, n_sections = sweep_page(root, found, out, thesis, _draw_map,
                                  warn=lambda line: typer.echo(line, err=True))
    typer.echo(f"wrote {page} ({n_sections} sections)")
