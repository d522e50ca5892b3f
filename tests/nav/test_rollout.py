"""Reference policies, the nav run directory and `oih report nav`, through the CLI."""

import json

import pandas as pd
import pytest

from navsim.catalog import ROOM_TYPES
from navsim.env import NavConfig
from navsim.rollout import RolloutConfig, run_episodes, spl
from reports.nav_tables import nav_metrics, nav_tables

COLUMNS = ["episode", "room_type", "scene", "target", "success", "steps", "shortest_path",
           "spl", "return"]


def test_spl_definition():
    assert spl(True, 5, 5) == 1.0 and spl(True, 5, 10) == 0.5 and spl(False, 5, 5) == 0.0
    assert spl(True, 5, 3) == 1.0


def test_oracle_is_perfect_and_random_is_far_below():
    env = NavConfig(split="val", resolution=32)
    oracle = pd.DataFrame(run_episodes(env, RolloutConfig("oracle", episodes=25)))
    m = nav_metrics(oracle)
    assert len(oracle) == 25 * len(ROOM_TYPES) and m["SR"] == 100.0 and m["SPL"] == 100.0
    assert (oracle.steps == oracle.shortest_path).all()
    assert (oracle["return"] == (5.0 - 0.01 * (oracle.steps - 1)).round(4)).all()
    rand = pd.DataFrame(run_episodes(env, RolloutConfig("random", episodes=60, seed=1)))
    r = nav_metrics(rand)
    assert r["SR"] < 15.0 and r["SPL"] < 10.0
    assert set(rand.room_type) == set(ROOM_TYPES)
    # every method gets the same evaluation episodes
    key = ["room_type", "scene", "target", "start_state"]
    for room, sub in rand.groupby("room_type"):
        first = sub[key].head(25).reset_index(drop=True)
        assert first.equals(oracle[oracle.room_type == room][key].reset_index(drop=True))


def test_cli_rollout_writes_run_dir_and_report(oih, tmp_path):
    runs = []
    for policy, seed in (("oracle", 0), ("random", 1), ("random", 2)):
        out = tmp_path / f"{policy}{seed}"
        res = oih("nav", "rollout", "--policy", policy, "--split", "val", "--episodes", "8",
                  "--seed", str(seed), "--resolution", "32", "--out", str(out),
                  *(["--video"] if policy == "oracle" else []))
        assert res.returncode == 0, res.stderr
        meta = json.loads((out / "run.json").read_text())
        assert meta["status"] == "complete" and meta["world"] == "nav"
        assert meta["config"]["method"] == policy and meta["seed"] == seed
        df = pd.read_csv(out / "episodes.csv")
        assert list(df.columns[:9]) == COLUMNS and len(df) == 8 * len(ROOM_TYPES)
        runs.append(out)
    assert list((tmp_path / "oracle0" / "videos").glob("*.gif"))
    summary, rooms = nav_tables(runs)
    assert list(summary.method) == ["oracle", "random"]
    assert summary.loc[1, "runs"] == 2 and "±" in summary.loc[1, "SR"]
    res = oih("report", "nav", *map(str, runs), "--out", str(tmp_path / "t.md"))
    assert res.returncode == 0, res.stderr
    assert "SPL>5" in res.stdout and "bathroom" in res.stdout and "100.00 / 100.00" in res.stdout
    assert (tmp_path / "t.md").is_file()
    again = oih("nav", "rollout", "--policy", "oracle", "--split", "val", "--episodes", "2",
                "--out", str(runs[0]))
    assert again.returncode == 2 and "--force" in again.stderr


@pytest.mark.parametrize("args, message", [
    (["nav", "rollout", "--policy", "greedy", "--out", "X"], "unknown policy"),
    (["nav", "rollout", "--split", "dev", "--out", "X"], "unknown split"),
    (["nav", "rollout", "--rooms", "garage", "--out", "X"], "unknown room type"),
    (["nav", "rollout", "--episodes", "0", "--out", "X"], "episodes must be a positive"),
    (["nav", "rollout", "--out", "/proc/oih-nope/run"], "cannot write"),
    (["nav", "scenes", "show", "kitchen", "31"], "out of range"),
    (["nav", "scenes", "show", "attic", "3"], "unknown room type"),
    (["nav", "scenes", "show", "kitchen", "3", "--out", "/proc/nope/x.png"], "cannot write"),
    (["report", "nav", "/nonexistent-run"], "not a run directory"),
    (["nav", "perception", "train", "--epochs", "0"], "epochs must be a positive"),
    (["nav", "perception", "train", "--out", "/proc/nope/e.pt"], "cannot write"),
    (["nav", "prior", "build", "--out", "prior.txt"], "unknown prior format"),
    (["nav", "cache", "build", "--split", "val", "--encoder", "/nope.pt"], "does not exist"),
    (["nav", "cache", "build", "--split", "val", "--encoder", "none", "--images",
      "--cache-dir", "/proc/nope"], "cannot write"),
    (["nav", "cache", "build", "--split", "val", "--encoder", "none", "--cache-dir",
      "/tmp/oih-never-built"], "needs a visual input"),
])
def test_bad_input_one_clear_line(oih, args, message, tmp_path):
    args = [str(tmp_path / "X") if a == "X" else a for a in args]
    res = oih(*args)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], lines
    assert "Traceback" not in res.stderr


def test_episode_records_do_not_depend_on_which_other_rooms_run():
    cols = ["scene", "target", "start_state", "success", "steps", "return"]
    cfg = RolloutConfig("random", episodes=6, seed=4)
    alone = pd.DataFrame(run_episodes(NavConfig(split="val", rooms="bathroom", resolution=16),
                                      cfg))
    both = pd.DataFrame(run_episodes(NavConfig(split="val", rooms="bathroom,kitchen",
                                               resolution=16), cfg))
    sub = both[both.room_type == "bathroom"].reset_index(drop=True)
    assert alone[cols].equals(sub[cols])


def test_report_keeps_different_splits_apart(oih, tmp_path):
    from reports.nav_tables import nav_tables

    runs = []
    for split in ("val", "test"):
        out = tmp_path / split
        res = oih("nav", "rollout", "--policy", "oracle", "--split", split, "--rooms",
                  "bathroom", "--episodes", "2", "--out", out, timeout=300)
        assert res.returncode == 0, res.stderr
        runs.append(out)
    summary, _ = nav_tables(runs)
    assert list(summary.split) == ["val", "test"] and list(summary.runs) == [1, 1]
    assert set(summary.rooms) == {"bathroom"}


def test_failed_outputs_leave_no_files(oih, tmp_path):
    bad = tmp_path / "x.jpgz"
    res = oih("nav", "scenes", "show", "kitchen", "3", "--out", bad, timeout=300)
    assert res.returncode == 2 and not bad.exists()
