"""The one "mean ± std" cell and the formats of a ResultTable, on hand-built tables."""

from __future__ import annotations

import math

import pandas as pd

from reports.result_table import (
    MISSING,
    Metric,
    ResultTable,
    mean_and_std,
    mean_std,
)

NAN = math.nan


def test_mean_std_cell():
    assert mean_std(1.23456, 0.5, 2) == "1.23 ± 0.50"
    assert mean_std(1.23456, NAN, 3) == "1.235"  # a single run: no ±
    assert mean_std(1.0, None, 2) == "1.00"
    assert mean_std(NAN, 0.5, 2) == MISSING and mean_std(None, None, 2) == MISSING


def test_mean_and_std_leave_undefined_values_out():
    mean, std = mean_and_std([10.0, NAN, 20.0])
    assert mean == 15.0 and math.isclose(std, math.sqrt(50))  # ddof=1 over the two
    mean, std = mean_and_std([NAN, 7.0])
    assert mean == 7.0 and math.isnan(std)
    assert all(math.isnan(x) for x in mean_and_std([NAN, NAN]))
    assert all(math.isnan(x) for x in mean_and_std([]))


def table() -> ResultTable:
    keys = pd.DataFrame({"Scenario": ["a", "a"], "Method": ["x", "y"]})
    return ResultTable(keys, pd.DataFrame({"SR": [0.5, NAN]}), pd.DataFrame({"SR": [0.1, NAN]}),
                       [2, 1], [Metric("sr", "SR", 2, True)], ["Scenario"], note="n")


def test_formats_of_a_table_with_an_undefined_cell():
    t = table()
    text, bold = t.cells()
    # two runs, std 0.1: t_{0.975,1} * 0.1 / sqrt(2) = 0.898
    assert text["SR"].tolist() == ["0.50 ± 0.90", MISSING]
    assert not bold["SR"].any()  # one defined value has nothing to beat
    latex = t.to_latex()
    # key columns left-aligned, every other column (metrics, Runs) right-aligned
    assert latex.startswith("\\begin{tabular}{llrr}")
    assert "0.50 $\\pm$ 0.90" in latex and latex.rstrip().endswith("% n")
    assert t.render(".CSV").splitlines()[0] == "Scenario,Method,SR mean,SR std,SR ci95,Runs"
    assert f"<td>{MISSING}</td>" in t.to_html()
