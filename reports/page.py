"""Report pages: the result tables of found runs (`oih report table`) and one static HTML
page with every table and figure of a sweep (`oih report html`).

- `result_tables`, `tables_text`: the drive and nav result tables of the runs found, the
  thesis' numbers beside ours and whether its claimed orderings hold (`reports.claims`),
  as one Markdown, CSV, LaTeX or HTML text.
- `sweep_page`: the HTML page of a sweep root: tables, trials, training curves, value
  error and maps (figure files beside the page).
- `Section`, `write_page`, `trials_html`: the page's parts and the writing of index.html.

The page carries a small script that, once the page has loaded, sets
``data-images-loaded`` on <body> to "yes" when every <img> decoded (naturalWidth > 0),
"broken" when one did not, so a headless browser can check that the page renders with
its pictures (tests/cli/test_report.py does, in Chromium).
"""

from __future__ import annotations

import html
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from reports.claims import verdict_lines
from reports.curves import training_figures, value_error_figure
from reports.drive_tables import drive_result_table
from reports.maps import map_name, map_runs
from reports.nav_tables import nav_result_table
from reports.records import atomic_write_text
from reports.result_table import ResultTable, add_thesis, thesis_numbers
from reports.runs import FoundRuns, sweep_manifest

# draw_map(world, run directory, image) -> image: the caller brings the worlds (SUMO
# geometry, generated scenes), which reports never import.
MapDrawer = Callable[[str, Path, Path], Path]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 1200px;
       color: #222; padding: 0 1rem; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.2rem; margin-top: 2rem; }
table.results { border-collapse: collapse; font-size: 0.85rem; margin: 0.5rem 0; }
table.results th, table.results td { border-bottom: 1px solid #ccc; padding: 0.25rem 0.5rem;
       text-align: right; white-space: nowrap; }
table.results th { background: #f3f3f3; }
.scroll { overflow-x: auto; } .note, .meta { color: #555; font-size: 0.85rem; }
figure { margin: 1rem 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #555; font-size: 0.85rem; } .problem { color: #a33; }
"""

_CHECK = """
<script>
function oihCheckImages() {
  const imgs = Array.from(document.images);
  const broken = imgs.some(i => i.complete && i.naturalWidth === 0);
  const done = imgs.every(i => i.complete && i.naturalWidth > 0);
  document.body.dataset.imageCount = String(imgs.length);
  document.body.dataset.imagesLoaded = broken ? "broken" : (done ? "yes" : "pending");
}
window.addEventListener("load", oihCheckImages);
</script>
"""


@dataclass
class Section:
    """A heading with an HTML table, or a figure file (relative to the page), or a problem."""

    heading: str
    """The section's <h2>."""
    table_html: str = ""
    """An HTML table, inserted as it is."""
    image: str = ""
    """A figure's file name, relative to the page."""
    caption: str = ""
    """The figure's caption."""
    problem: str = ""
    """Why the figure is missing (shown instead of it)."""


def write_page(out_dir: str | Path, title: str, meta: str, sections: list[Section]) -> Path:
    """Write OUT_DIR/index.html; figures must already be inside OUT_DIR."""
    parts = [f"<h1>{html.escape(title)}</h1>", f"<p class=\"meta\">{html.escape(meta)}</p>"]
    for s in sections:
        parts.append(f"<h2>{html.escape(s.heading)}</h2>")
        if s.table_html:
            parts.append(f"<div class=\"scroll\">{s.table_html}</div>")
        if s.image:
            parts.append(f"<figure><img src=\"{html.escape(s.image)}\" alt=\""
                         f"{html.escape(s.heading)}\"><figcaption>{html.escape(s.caption)}"
                         "</figcaption></figure>")
        if s.problem:
            parts.append(f"<p class=\"problem\">{html.escape(s.problem)}</p>")
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style>{_CHECK}</head>\n"
            "<body data-images-loaded=\"pending\">\n" + "\n".join(parts) + "\n</body></html>\n")
    out = Path(out_dir) / "index.html"
    atomic_write_text(out, page)
    return out


# ---- tables -----------------------------------------------------------------------------
def result_tables(found: FoundRuns, thesis: str | None) -> list[tuple[str, ResultTable]]:
    """(world, ResultTable) for each world with evaluation runs. `thesis`: the thesis table
    to put beside ours (None: the sweep's, from ROOT/sweep.json; "none": no thesis)."""
    thesis = found.thesis if thesis is None else (None if thesis == "none" else thesis)
    tables = []
    for world, build in (("drive", drive_result_table), ("nav", nav_result_table)):
        runs = found.table[world]
        if not runs:
            continue
        table = build(runs)
        if thesis:
            data = thesis_numbers()
            if thesis not in data:
                raise ValueError(f"unknown thesis table {thesis!r}; valid: {', '.join(data)}, "
                                 "none")
            if data[thesis].get("world") == world:
                add_thesis(table, thesis, data)
                # a table's claims are about its own world's methods
                if table.per_run is not None:
                    table.verdicts += verdict_lines(thesis, table.per_run)
        tables.append((world, table))
    return tables


def tables_text(tables: list[tuple[str, ResultTable]], suffix: str) -> str:
    """The tables in the format of `suffix` (.md, .csv, .tex, .html), one after another."""
    # a blank line between tables, except in CSV: there the next table's header row follows
    # the last data row, as the file has always been written
    sep = "" if suffix.lower() == ".csv" else "\n"
    return sep.join(t.render(suffix) for _, t in tables)


# ---- the sweep's page -------------------------------------------------------------------
def trials_html(root: Path) -> str:
    """The sweep's trials with status and wall time, from ROOT/sweep.json ("" without)."""
    manifest = sweep_manifest(root)
    rows = [{"trial": t.get("name"), "status": t.get("status"), "wall s": t.get("wall_s", ""),
             "error": t.get("error", "")} for t in manifest.get("trials", [])
            if isinstance(t, dict)]
    if not rows:
        return ""
    head = (f"<p class=\"meta\">preset {manifest.get('preset')} at scale "
            f"{manifest.get('scale')}, backend {manifest.get('backend')}</p>")
    return head + pd.DataFrame(rows).to_html(index=False, border=0, classes="results")


def sweep_page(root: Path, found: FoundRuns, out: Path, thesis: str | None,
               draw_map: MapDrawer, warn: Callable[[str], None]) -> tuple[Path, int]:
    """Write OUT/index.html and its figures for the runs `found` in or under `root`
    (`reports.runs.find_runs`; OUT must exist); returns the page and its number of sections.
    A figure that cannot be drawn becomes a section that says why, and `warn` is told."""
    sections = [Section(f"Table: {w} evaluation runs", table_html=t.to_html())
                for w, t in result_tables(found, thesis)]
    trials = trials_html(root)
    if trials:
        sections.append(Section("Trials", table_html=trials))

    def figure(heading: str, name: str, draw: Callable[[Path], object], caption: str) -> None:
        try:
            draw(out / name)
            sections.append(Section(heading, image=name, caption=caption))
        except (ValueError, OSError) as exc:
            sections.append(Section(heading, problem=f"not drawn: {exc}"))
            warn(f"warning: {heading}: {exc}")

    if any(found.train.values()):
        curves: dict[str, Path] = {}
        figure("Training curves", "curves.png",
               lambda p: curves.update(training_figures(found, p)),
               "mean ± std over seeds per method (thesis figure 6.2)")
        if "drive" in curves and "nav" in curves:  # nav has its own file beside drive's
            sections.append(Section("Training curves (nav)", image=curves["nav"].name,
                                    caption="training success rate, mean ± std over seeds"))
    if found.value_error:
        figure("Value-estimation error per time step", "value-error.png",
               lambda p: value_error_figure(found.value_error, p),
               "mean L2 error per step ± spread over trajectories (thesis figure 4.3)")
    for world, run_dir in map_runs(found):
        name = map_name([root], run_dir)
        if world == "drive":
            figure(f"Trajectories and crashes: {run_dir.relative_to(root)}", name,
                   lambda p, d=run_dir: draw_map("drive", d, p),
                   "first episode; colour = decision step, red dots = crashes, orange "
                   "crosses = off-route (thesis figure 2.2)")
        else:
            figure(f"Navigation episodes: {run_dir.relative_to(root)}", name,
                   lambda p, d=run_dir: draw_map("nav", d, p),
                   "top-down: target outlined in red, start pose arrow (and the path where the "
                   "run records trajectories.csv)")
    n_runs = sum(map(len, found.table.values())) + sum(map(len, found.train.values()))
    meta = f"{n_runs} run directories under {root}"
    if found.thesis:
        meta += f"; preset maps to the thesis' {found.thesis}"
    page = write_page(out, f"oih sweep report: {root.name}", meta, sections)
    return page, len(sections)
