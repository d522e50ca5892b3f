"""Result tables: mean ± 95 % confidence half-width cells, the best per column in bold and
the thesis' own numbers beside ours, written as Markdown, CSV, LaTeX or HTML (`oih report
table`, `oih report html`).

- `MISSING`: the one marker of an undefined value, in every table of reports/.
- `mean_ci`, `t_halfwidth`: the "mean ± half-width" cell of a t-interval over runs (these
  tables and `oih report drive`); `mean_std`, `mean_and_std`: the "mean ± std" cell
  (`oih report nav`).
- `Metric`, `ResultTable`, `TABLE_FORMATS`: a table of groups by metrics, in four formats.
- `thesis_numbers`, `add_thesis`: the thesis' numbers (reports/data/thesis_numbers.yaml).

The tables are built by `reports.drive_tables.drive_result_table` and
`reports.nav_tables.nav_result_table`. Rows are groups of evaluation runs (drive: scenario,
method, emotion; nav: method, split, setup, rooms); a cell is the mean over the group's
runs ± the half-width of its 95 % t-interval (a single run: "± n/a"; the CSV also keeps the
sample std). "Best" is decided
among rows that share everything but the method (the same scenario and emotion, or split
and setup), so a table that mixes scenarios never compares across them. Thesis columns,
headed "(thesis)", hold the thesis' text verbatim for rows that match one of its rows;
their best is bolded among themselves.
"""

from __future__ import annotations

import html
import io
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
import pandas as pd

TABLE_FORMATS = (".md", ".csv", ".tex", ".html")
MISSING = "n/a"  # the cell of a value that is undefined (no run, no episode of the kind)


def mean_std(mean: float | None, std: float | None, decimals: int) -> str:
    """The cell "mean ± std" with `decimals` decimals; the mean alone when the std is
    undefined (a single run), `MISSING` when the mean is."""
    if mean is None or math.isnan(mean):
        return MISSING
    if std is None or math.isnan(std):
        return f"{mean:.{decimals}f}"
    return f"{mean:.{decimals}f} ± {std:.{decimals}f}"


CI_LEVEL = 0.95
CI_NOTE = ("mean ± half-width of the 95 % t-interval over runs (seeds), t with n - 1 degrees "
           f"of freedom; \"± {MISSING}\": a single run, no interval")


def t_halfwidth(std: float | None, n: int | float, level: float = CI_LEVEL) -> float:
    """Half-width of the two-sided t confidence interval of a mean of `n` values with sample
    std `std`: t_{(1+level)/2, n-1} * std / sqrt(n); NaN when undefined (n < 2)."""
    if std is None or math.isnan(std) or n is None or math.isnan(n) or n < 2:
        return math.nan
    from scipy import stats  # scipy is heavy; only tables need it

    return float(stats.t.ppf((1 + level) / 2, int(n) - 1) * std / math.sqrt(n))


def mean_ci(mean: float | None, half: float | None, decimals: int) -> str:
    """The cell "mean ± half-width"; "mean ± n/a" when the interval is undefined (a single
    run), `MISSING` when the mean is."""
    if mean is None or math.isnan(mean):
        return MISSING
    if half is None or math.isnan(half):
        return f"{mean:.{decimals}f} ± {MISSING}"
    return f"{mean:.{decimals}f} ± {half:.{decimals}f}"


def mean_and_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and sample std (ddof=1) of the defined (non-NaN) values; NaN where undefined
    (no values, or a single one for the std)."""
    defined = np.asarray([v for v in values if not math.isnan(v)], float)
    if not len(defined):
        return math.nan, math.nan
    if len(defined) == 1:
        return float(defined[0]), math.nan
    return float(defined.mean()), float(defined.std(ddof=1))


@dataclass(frozen=True)
class Metric:
    """One column of a result table."""

    key: str
    """The metric's name in the per-run values (``success_rate``, ``SPL``, ...)."""
    header: str
    """Column header."""
    decimals: int
    """Decimals shown in a cell."""
    higher_is_better: bool
    """Which end of the column is bolded as the best."""


@dataclass
class ResultTable:
    """One table: key columns, per-metric mean/std, run counts, optional thesis columns."""

    keys: pd.DataFrame
    """One row per group: the key columns (Scenario, Method, Emotion; Method, Split, ...)."""
    means: pd.DataFrame
    """Metric header -> the mean over the group's runs."""
    stds: pd.DataFrame
    """Metric header -> the sample std over the group's runs (NaN for a single run)."""
    runs: list[int]
    """Runs per group."""
    metrics: list[Metric]
    """The metric columns, in order."""
    context: list[str]
    """Key columns whose rows compete for "best" (all keys but the method)."""
    thesis: dict[str, list[str]] = field(default_factory=dict)
    """Header of a thesis column -> one text cell per row ("" where unmatched)."""
    thesis_after: dict[str, str] = field(default_factory=dict)
    """Header of a thesis column -> the metric header it stands beside."""
    thesis_better: dict[str, bool] = field(default_factory=dict)
    """Header of a thesis column -> whether higher is better (its metric's)."""
    note: str = ""
    """Printed below the table: what the cells are."""
    counts: pd.DataFrame | None = None
    """Metric header -> the defined values behind each mean (None: `runs`), the n of the
    t-interval: a run whose value is undefined (CV of a lone agent) does not count."""
    verdicts: list[str] = field(default_factory=list)
    """Lines printed under the note: evaluation noise, whether the thesis' orderings hold."""
    per_run: pd.DataFrame | None = None
    """One row per run (keys by name, metrics, ``source``), for the ordering tests."""

    def halfwidths(self, header: str) -> list[float]:
        """The 95 % t-interval half-width of each row's mean of metric `header`."""
        ns = self.counts[header].tolist() if self.counts is not None else self.runs
        return [t_halfwidth(s, n) for s, n in zip(self.stds[header].tolist(), ns, strict=True)]

    # ---- cells --------------------------------------------------------------------
    def _best(self, values: list[float], higher: bool) -> list[bool]:
        out = [False] * len(values)
        groups = self.keys[self.context].astype(str).agg("|".join, axis=1) \
            if self.context else pd.Series([""] * len(values))
        for g in dict.fromkeys(groups):
            idx = [i for i, k in enumerate(groups) if k == g
                   and values[i] is not None and not math.isnan(values[i])]
            if len(idx) < 2:
                continue
            best = (max if higher else min)(values[i] for i in idx)
            if all(values[i] == best for i in idx):
                continue  # a tie of every row marks nothing
            for i in idx:
                out[i] = values[i] == best
        return out

    def cells(self) -> tuple[pd.DataFrame, pd.DataFrame]:
        """Display strings and a same-shaped mask of the cells to bold."""
        text = self.keys.copy()
        bold = pd.DataFrame(False, index=text.index, columns=text.columns)
        for m in self.metrics:
            means = self.means[m.header].tolist()
            halves = self.halfwidths(m.header)
            text[m.header] = [mean_ci(a, h, m.decimals) for a, h in zip(means, halves,
                                                                         strict=True)]
            bold[m.header] = self._best(means, m.higher_is_better)
            for head, beside in self.thesis_after.items():
                if beside == m.header:
                    cells = self.thesis[head]
                    text[head] = cells
                    bold[head] = self._best([_thesis_mean(c) for c in cells],
                                            self.thesis_better[head])
        text["Runs"] = [str(r) for r in self.runs]
        bold["Runs"] = False
        return text, bold

    # ---- formats ------------------------------------------------------------------
    def to_markdown(self) -> str:
        text, bold = self.cells()
        shown = text.where(~bold, "**" + text + "**")
        out = shown.to_markdown(index=False, disable_numparse=True) + "\n"
        if self.note:
            out += f"\n{self.note}\n"
        if self.verdicts:
            out += "\n" + "".join(f"{line}  \n" for line in self.verdicts)
        return out

    def to_html(self) -> str:
        text, bold = self.cells()
        esc = text.map(html.escape)
        shown = esc.where(~bold, "<b>" + esc + "</b>")
        shown.columns = [html.escape(c) for c in shown.columns]
        table = shown.to_html(index=False, escape=False, border=0, classes="results")
        notes = [self.note] if self.note else []
        return table + "".join(f"\n<p class=\"note\">{html.escape(n)}</p>"
                               for n in notes + self.verdicts) + ("\n" if notes else "")

    def to_latex(self) -> str:
        text, bold = self.cells()
        shown = text.map(_tex).where(~bold, "\\textbf{" + text.map(_tex) + "}")
        keys = list(self.keys.columns)
        values = [c for c in text.columns if c not in keys]  # metrics, thesis columns, Runs
        cols = "l" * len(keys) + "r" * len(values)
        lines = [f"\\begin{{tabular}}{{{cols}}}", "\\hline",
                 " & ".join(_tex(c) for c in text.columns) + " \\\\", "\\hline"]
        lines += [" & ".join(row) + " \\\\" for row in shown.itertuples(index=False)]
        lines += ["\\hline", "\\end{tabular}"]
        lines += [f"% {n}" for n in ([self.note] if self.note else []) + self.verdicts]
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """Numbers, not strings: `<metric> mean`, `<metric> std`, `<metric> ci95` (the
        t-interval's half-width), thesis text, runs."""
        frame = self.keys.copy()
        for m in self.metrics:
            frame[f"{m.header} mean"] = self.means[m.header].to_numpy()
            frame[f"{m.header} std"] = self.stds[m.header].to_numpy()
            frame[f"{m.header} ci95"] = self.halfwidths(m.header)
            for head, beside in self.thesis_after.items():
                if beside == m.header:
                    frame[head] = self.thesis[head]
        frame["Runs"] = self.runs
        buf = io.StringIO()
        frame.to_csv(buf, index=False)
        return buf.getvalue()

    def render(self, suffix: str) -> str:
        return {".md": self.to_markdown, ".csv": self.to_csv, ".tex": self.to_latex,
                ".html": self.to_html}[suffix.lower()]()


def _matches(ours, theirs, protocol: dict | None = None) -> bool:
    """A key cell of ours equals the thesis row's; with a `protocol`, also a variant of the
    method whose label names only the protocol's values ("foresi (hp.sigma2_max 0.9)")."""
    ours, theirs = str(ours), str(theirs)
    if ours == theirs or not protocol:
        return ours == theirs
    base, sep, said = ours.partition(" (")
    if base != theirs or not sep or not said.endswith(")"):
        return False
    pairs = [part.rsplit(" ", 1) for part in said[:-1].split(", ")]
    return all(len(p) == 2 and str(protocol.get(p[0])) == p[1] for p in pairs)


def _thesis_mean(text: str) -> float:
    found = re.match(r"\s*(-?[0-9.]+)", text or "")
    return float(found.group(1)) if found else float("nan")


_TEX = {"&": r"\&", "%": r"\%", "#": r"\#", "_": r"\_", "$": r"\$", "{": r"\{", "}": r"\}",
        "~": r"\textasciitilde{}", "^": r"\^{}", "\\": r"\textbackslash{}"}


def _tex(value: str) -> str:
    out = "".join(_TEX.get(ch, ch) for ch in str(value))
    return out.replace("±", r"$\pm$").replace(">", r"\textgreater{}")


# ---- the thesis' numbers ----------------------------------------------------------------
def thesis_numbers() -> dict:
    """The shipped thesis numbers: id (table-6-1, ...) -> world, source, unit, columns, rows."""
    import yaml

    text = (resources.files("reports") / "data" / "thesis_numbers.yaml").read_text()
    return yaml.safe_load(text)


def add_thesis(table: ResultTable, thesis_id: str, data: dict | None = None) -> ResultTable:
    """Put the thesis' cells of `thesis_id` beside ours, for rows whose keys match (a
    method's variant matches when its label names only the entry's `protocol` values;
    `data`: the entries to use instead of the shipped thesis_numbers.yaml)."""
    data = thesis_numbers() if data is None else data
    if thesis_id not in data:
        raise ValueError(f"unknown thesis table {thesis_id!r}; valid: {', '.join(data)}")
    entry = data[thesis_id]
    by_key = {m.key: m for m in table.metrics}
    percent = entry.get("unit") == "percent"
    lowered = {c.lower(): c for c in table.keys.columns}
    matched: set[int] = set()
    protocol = entry.get("protocol") or {}
    for col, key in entry["columns"].items():
        metric = by_key.get(key)
        if metric is None:
            continue
        head = f"{metric.header} (thesis{', %' if percent else ''})"
        cells = []
        for _, row in table.keys.iterrows():
            cell = ""
            for i, trow in enumerate(entry["rows"]):
                match = trow.get("match")
                if match and all(_matches(row.get(lowered.get(k, k), ""), v,
                                          protocol if k == "method" else None)
                                 for k, v in match.items()):
                    cell = str(trow["values"].get(col, ""))
                    matched.add(i)
                    break
            cells.append(cell)
        table.thesis[head], table.thesis_after[head] = cells, metric.header
        table.thesis_better[head] = metric.higher_is_better
    unmatched = [r["label"] for i, r in enumerate(entry["rows"]) if i not in matched]
    note = (f"Columns headed (thesis) are the thesis' own numbers, {entry['source']}, "
            f"not measured here.")
    if unmatched:
        note += f" Thesis rows without a row of ours: {'; '.join(unmatched)}."
    table.note = f"{table.note} {note}".strip()
    return table

