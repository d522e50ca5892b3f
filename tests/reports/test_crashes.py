"""`oih report crashes`: crash rates per SUMO collision type, on hand-made run directories."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from reports.crashes import crash_kinds, crash_table
from reports.records import RunDir, RunDirError
from tests.reports.test_drive_tables import make_run, row


def crash(ep, agent, kind, metres):
    return {**row(ep, agent, "crash", 0.0, 30.0, distance_m=metres), "crash_with": "x",
            "crash_kind": kind}


def plain(ep, agent, outcome="success"):
    return {**row(ep, agent, outcome, 10.0, 30.0), "crash_with": "", "crash_kind": ""}


# Episode 0: 4 agents, a junction and a rear-end crash; episode 1: 2 agents, one side
# crash and one SUMO "frontal" (counted as other).
ROWS_A = [plain(0, "a0"), plain(0, "a1", "timeout"), crash(0, "a2", "junction", 120.0),
          crash(0, "a3", "collision", 20.0),
          crash(1, "a0", "side", 60.0), crash(1, "a1", "frontal", 80.0)]
# One episode of 5 agents: two junction crashes.
ROWS_B = [plain(0, "a0"), plain(0, "a1"), plain(0, "a2"), crash(0, "a3", "junction", 100.0),
          crash(0, "a4", "junction", 140.0)]


def test_kinds_by_hand_add_up_to_the_crash_rate():
    a = crash_kinds(pd.DataFrame(ROWS_A))
    # per episode (kind crashes / agents), then the mean over the two episodes
    assert a["junction"] == pytest.approx((1 / 4 + 0) / 2)
    assert a["collision"] == pytest.approx((1 / 4 + 0) / 2)
    assert a["side"] == pytest.approx((0 + 1 / 2) / 2)
    assert a["Other"] == pytest.approx((0 + 1 / 2) / 2)
    crash_rate = (2 / 4 + 2 / 2) / 2
    assert sum(a[k] for k in ("junction", "collision", "side", "Other")) == \
        pytest.approx(crash_rate)
    assert (a["junction_m"], a["collision_m"], a["side_m"]) == (120.0, 20.0, 60.0)
    b = crash_kinds(pd.DataFrame(ROWS_B))
    assert b["junction"] == pytest.approx(2 / 5) and b["junction_m"] == 120.0  # median
    assert b["collision"] == 0.0 and math.isnan(b["collision_m"])


def test_table_is_the_mean_and_t_interval_over_runs(tmp_path):
    runs = [make_run(tmp_path / "a", ROWS_A, method="ippo"),
            make_run(tmp_path / "b", ROWS_B, method="ippo")]
    numbers, display, note = crash_table(runs)
    assert len(display) == 1 and display["Runs"].tolist() == [2]
    junction = [1 / 8, 2 / 5]
    mean = sum(junction) / 2
    std = abs(junction[0] - junction[1]) / math.sqrt(2)
    assert numbers["junction_mean"].iloc[0] == pytest.approx(mean)
    assert numbers["junction_ci"].iloc[0] == pytest.approx(12.706204736174698 * std / math.sqrt(2))
    assert display["Junction"].iloc[0].startswith(f"{mean:.3f} ± ")
    assert display["Rear-end m"].iloc[0].startswith("20 ± ")  # run B has none: one value
    assert "add up to the crash rate" in note and "agents 4" in note


def test_runs_recorded_without_crash_kinds_are_refused(tmp_path):
    old = make_run(tmp_path / "old", [row(0, "a0", "crash", 0.0, 30.0)], method="ippo")
    with pytest.raises(RunDirError, match=r"old: episodes table lacks column\(s\) crash_kind"):
        crash_table([old])
    assert RunDir.open(old).status == "complete"


def test_a_crash_sumo_gave_no_type_counts_as_other_and_the_cli_writes_csv(tmp_path,
                                                                           oih_inprocess):
    rows = [plain(0, "a0"), crash(0, "a1", "", 50.0)]
    run = make_run(tmp_path / "run", rows, method="ippo")
    assert crash_kinds(pd.DataFrame(rows))["Other"] == pytest.approx(0.5)
    code, _, _ = oih_inprocess("report", "crashes", str(run), "--out", str(tmp_path / "c.csv"))
    table = pd.read_csv(tmp_path / "c.csv")
    assert code == 0 and table["Other mean"].tolist() == [0.5]
    assert table["Runs"].tolist() == [1] and "Junction m ci95" in table.columns
