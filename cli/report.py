"""`oih report ...`: tables from run directories."""

from __future__ import annotations

from pathlib import Path

import typer

from cli.errors import UserError

app = typer.Typer(no_args_is_help=True, help="Tables from run directories.")

TABLE_SUFFIXES = (".md", ".csv")


def _check_table_out(out: Path | None) -> None:
    """Refuse an --out whose suffix names no table format, before any work is done."""
    if out is not None and out.suffix.lower() not in TABLE_SUFFIXES:
        raise UserError(f"--out {out}: unknown table format {out.suffix or '(no suffix)'!r}; "
                        f"use {' or '.join(TABLE_SUFFIXES)}")
    if out is not None and not out.parent.is_dir():
        raise UserError(f"--out {out}: folder {out.parent} does not exist")
    if out is not None:
        probe_folder(out.parent, f"--out {out}")


def probe_folder(folder: Path, what: str) -> None:
    """Refuse a folder that cannot be written, before any work (and without leaving files)."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise UserError(f"{what}: cannot write to {folder}: {exc.strerror}") from None


def _warn_unfinished(runs) -> None:
    for run in runs:
        if run.run.status != "complete":
            typer.echo(f"warning: {run.path} is {run.run.status}; its episodes so far are "
                       "included", err=True)


@app.command("drive")
def drive(run_dirs: list[Path] = typer.Argument(..., help="drive run directories"),
          out: Path | None = typer.Option(None, help="also write the table (.md or .csv)"),
          ) -> None:
    """Driving table: one row per (scenario, method, emotion), mean ± std over runs."""
    from reports.drive_tables import (
        drive_summary,
        format_summary,
        load_drive_run,
        summary_to_csv,
        to_markdown,
    )
    from reports.records import atomic_write_text

    _check_table_out(out)
    runs = [load_drive_run(p) for p in run_dirs]
    _warn_unfinished(runs)
    summary = drive_summary(runs)
    markdown = to_markdown(format_summary(summary))
    typer.echo(markdown, nl=False)
    if out is not None:
        text = summary_to_csv(summary) if out.suffix.lower() == ".csv" else markdown
        atomic_write_text(out, text)
        typer.echo(f"wrote {out}", err=True)


@app.command("nav")
def nav(run_dirs: list[Path] = typer.Argument(..., help="nav run directories"),
        out: Path | None = typer.Option(None, help="also write both tables (.md or .csv)"),
        ) -> None:
    """Nav tables: SPL, SR, SPL>5, SR>5 (mean ± std over runs) and per-room SPL / SR."""
    from reports.nav_tables import nav_tables
    from reports.records import RunDir, atomic_write_text

    _check_table_out(out)
    for p in run_dirs:
        run = RunDir.open(p)
        if run.status != "complete":
            typer.echo(f"warning: {p} is {run.status}; its episodes so far are included",
                       err=True)
    summary, rooms = nav_tables(run_dirs)
    text = (summary.to_markdown(index=False) + "\n\nPer room type, SPL / SR (%):\n\n"
            + rooms.to_markdown(index=False) + "\n")
    typer.echo(text, nl=False)
    if out is not None:
        if out.suffix.lower() == ".csv":
            text = summary.merge(rooms, on=["method", "split", "setup"]).to_csv(index=False)
        atomic_write_text(out, text)
        typer.echo(f"wrote {out}", err=True)
