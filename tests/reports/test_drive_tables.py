"""Drive metrics, tables and `oih report drive` on hand-made run directories."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import pandas as pd
import pytest

from reports.drive_tables import (
    drive_runs_frame,
    drive_summary,
    drive_table,
    format_summary,
    noise_lines,
    summary_note,
    summary_to_csv,
    to_markdown,
)
from reports.metrics import episode_metrics, run_metrics
from reports.records import RunDir, RunDirError
from reports.runs import STALL_SINCE

HORIZON = 100
# The env settings of `make_run`'s runs as the summary's index holds them: horizon, cut
# (end_factor not recorded), agents, irrational fraction, life cap (not recorded), the
# respawn rule (not recorded: the rule of runs before the option, any), delay_done (not
# recorded: 0, ended agents taken out at once), the background vehicles (not recorded: 0),
# the emotion model (not recorded), the checkpoint evaluated and the actions (sampled or
# the mean; neither recorded), then the training settings that differ between the runs
# (these runs evaluate no training run: "-").
# horizon, cut, agents, irrational, life cap, respawn, delay_done, background, emotion
# model, checkpoint, actions, training
ENV = ("100", "-", "4", "-", "-", "any", "0", "0", "-", "-", "-", "-")
# a noisy run made today that does not record its emotion model ran today's default
NOISY_ENV = (*ENV[:8], "stall", *ENV[9:])
# t_{0.975} quantiles with 1 and 2 degrees of freedom (two and three runs), from a t table.
T1, T2 = 12.706204736174698, 4.302652729911275


def row(ep, agent, outcome, ret, speed, **extra):
    base = dict(episode=ep, agent=agent, spawn_step=0, end_step=50, outcome=outcome,
                distance_m=100.0, mean_speed_kmh=speed, irrational=0, mean_emotion=0.0,
                max_emotion=0.0, entry="w_in", exit="e_out", end_x=1.0, end_y=2.0)
    base["return"] = ret
    base.update(extra)
    # keep the contract's column order
    order = ["episode", "agent", "spawn_step", "end_step", "outcome", "return", "distance_m",
             "mean_speed_kmh", "irrational", "mean_emotion", "max_emotion", "entry", "exit",
             "end_x", "end_y"]
    return {k: base[k] for k in order}


# Run A: episode 0 has one of each outcome, episode 1 two successes.
ROWS_A = [row(0, "a0", "success", 10.0, 20.0), row(0, "a1", "crash", 20.0, 30.0),
          row(0, "a2", "off_route", 30.0, 40.0), row(0, "a3", "timeout", 40.0, 10.0),
          row(1, "a0", "success", 10.0, 50.0), row(1, "a1", "success", 30.0, 30.0)]
# Run B (same group as A): one episode, equal returns.
ROWS_B = [row(0, "a0", "success", 30.0, 30.0), row(0, "a1", "success", 30.0, 30.0),
          row(0, "a2", "crash", 30.0, 60.0)]
# Run C (emotion obs): one episode of a single agent (CV undefined).
ROWS_C = [row(0, "a0", "success", 12.0, 24.0)]

# Hand-computed values.
CV_A0 = math.sqrt(500 / 3) / 25  # returns 10,20,30,40: std(ddof=1) = sqrt(500/3), mean 25
CV_A1 = math.sqrt(200) / 20  # returns 10,30
RUN_A = dict(episode_return=70.0, cv=(CV_A0 + CV_A1) / 2, success_rate=0.625, safety=0.25,
             crash_rate=0.125, off_route_rate=0.125, avg_velocity_kmh=32.5, efficiency=0.005)
RUN_B = dict(episode_return=90.0, cv=0.0, success_rate=2 / 3, safety=1 / 3, crash_rate=1 / 3,
             off_route_rate=0.0, avg_velocity_kmh=40.0, efficiency=0.01)


def make_run(path, rows, *, emotion="off", policy="ippo", method=None, world="drive",
             status="complete", scenario="t-intersection", horizon=HORIZON, **env):
    cfg = dict(scenario=scenario, emotion=emotion, horizon=horizon, num_agents=4,
               decision_repeat=5, step_length=0.1, **env)
    cfg["method" if method else "policy"] = method or policy
    run = RunDir.create(path, world=world, command="test", config=cfg, seed=0)
    if rows:
        run.append_rows("episodes.csv", rows)
    if status != "running":
        run.set_status(status)
    return path


@pytest.fixture
def runs(tmp_path):
    return [make_run(tmp_path / "a", ROWS_A), make_run(tmp_path / "b", ROWS_B),
            make_run(tmp_path / "c", ROWS_C, emotion="obs")]


# ---- metrics ----------------------------------------------------------------------------
def test_episode_metrics_by_hand():
    m = episode_metrics(pd.DataFrame(ROWS_A), HORIZON)
    assert list(m.index) == [0, 1]
    e0, e1 = m.loc[0], m.loc[1]
    assert e0["episode_return"] == pytest.approx(100.0)
    assert e0["cv"] == pytest.approx(CV_A0)
    assert e0["success_rate"] == pytest.approx(0.25)
    assert e0["crash_rate"] == pytest.approx(0.25)
    assert e0["off_route_rate"] == pytest.approx(0.25)
    assert e0["safety"] == pytest.approx(0.5)  # crash + off-route, timeouts are no failure
    assert e0["avg_velocity_kmh"] == pytest.approx(25.0)
    assert e0["efficiency"] == pytest.approx((1 - 1 - 1) / HORIZON)
    assert e0["agents"] == 4
    assert e1["cv"] == pytest.approx(CV_A1)
    assert e1["safety"] == 0.0
    assert e1["efficiency"] == pytest.approx(2 / HORIZON)


def test_run_metrics_mean_over_episodes():
    m = run_metrics(pd.DataFrame(ROWS_A), HORIZON)
    for k, v in RUN_A.items():
        assert m[k] == pytest.approx(v), k
    assert m["episodes"] == 2


def test_cv_undefined_cases_are_nan_and_skipped():
    rows = [row(0, "a0", "success", 5.0, 10.0),  # one agent: CV undefined
            row(1, "a0", "crash", -1.0, 10.0), row(1, "a1", "crash", 1.0, 10.0),  # mean 0
            row(2, "a0", "success", 2.0, 10.0), row(2, "a1", "success", 4.0, 10.0)]
    m = episode_metrics(pd.DataFrame(rows), HORIZON)
    assert math.isnan(m.loc[0, "cv"]) and math.isnan(m.loc[1, "cv"])
    assert m.loc[2, "cv"] == pytest.approx(math.sqrt(2) / 3)
    assert run_metrics(pd.DataFrame(rows), HORIZON)["cv"] == pytest.approx(math.sqrt(2) / 3)


# ---- tables -----------------------------------------------------------------------------
def test_summary_groups_by_emotion_mean_and_std_over_runs(runs):
    s = drive_summary(runs)
    assert list(s.index) == [("t-intersection", "ippo", "off", *ENV),
                             ("t-intersection", "ippo", "obs", *NOISY_ENV)]
    g = s.loc[("t-intersection", "ippo", "off", *ENV)]
    assert g["runs"] == 2
    for k in RUN_A:
        assert g[f"{k}_mean"] == pytest.approx((RUN_A[k] + RUN_B[k]) / 2), k
        assert g[f"{k}_std"] == pytest.approx(abs(RUN_A[k] - RUN_B[k]) / math.sqrt(2)), k
    one = s.loc[("t-intersection", "ippo", "obs", *NOISY_ENV)]
    assert one["runs"] == 1 and math.isnan(one["success_rate_std"])
    assert math.isnan(one["cv_mean"])  # single agent


def test_three_runs_std_ddof1(tmp_path):
    # success rates 0, 0.5, 1 -> mean 0.5, sample std 0.5
    paths = [make_run(tmp_path / "r0", [row(0, "a", "crash", 1.0, 10.0),
                                        row(0, "b", "crash", 3.0, 10.0)]),
             make_run(tmp_path / "r1", [row(0, "a", "success", 1.0, 10.0),
                                        row(0, "b", "crash", 3.0, 10.0)]),
             make_run(tmp_path / "r2", [row(0, "a", "success", 1.0, 10.0),
                                        row(0, "b", "success", 3.0, 10.0)])]
    s = drive_summary(paths)
    assert s["success_rate_mean"].iloc[0] == pytest.approx(0.5)
    assert s["success_rate_std"].iloc[0] == pytest.approx(0.5)
    # 95 % t-interval: 4.303 * 0.5 / sqrt(3) = 1.242
    assert s["success_rate_ci"].iloc[0] == pytest.approx(T2 * 0.5 / math.sqrt(3))
    assert drive_table(paths)["Success Rate"].iloc[0] == "0.50 ± 1.24"


def test_display_table(runs):
    t = drive_table(runs)
    assert list(t.columns) == ["Scenario", "Policy", "Emotion", "Episode Return", "CV",
                               "Success Rate", "Safety", "Crash Rate", "Off-route Rate",
                               "Average Velocity (km/h)", "Efficiency", "Runs"]
    first, single = t.iloc[0], t.iloc[1]
    assert first["Emotion"] == "off" and first["Runs"] == 2
    # two runs: half-width t_{0.975,1} * std / sqrt(2), std = |a - b| / sqrt(2)
    assert first["Episode Return"] == "80.00 ± 127.06"
    assert first["Safety"] == f"{(0.25 + 1 / 3) / 2:.2f} ± {T1 * (1 / 3 - 0.25) / 2:.2f}"
    assert first["Efficiency"] == f"0.007 ± {T1 * 0.005 / 2:.3f}"
    # one run: no interval (± n/a), Runs says 1; undefined CV shows n/a
    assert single["Success Rate"] == "1.00 ± n/a" and single["Runs"] == 1
    assert single["CV"] == "n/a"
    md = to_markdown(t)
    assert "| Scenario" in md and "80.00 ± 127.06" in md and "t-interval" in md


def test_method_key_and_custom_group_by(tmp_path):
    a = make_run(tmp_path / "a", ROWS_A, method="copo")
    b = make_run(tmp_path / "b", ROWS_B, method="nepo", emotion="act")
    t = drive_table([a, b])
    assert "Method" in t.columns and list(t["Method"]) == ["copo", "nepo"]
    s = drive_summary([a, b], group_by=["scenario"])
    # grouped without the emotion, the emotion model (which qualifies it) splits nothing
    assert list(s.index) == [("t-intersection", *ENV[:8], *ENV[9:])] and s["runs"].iloc[0] == 2
    mixed = drive_table([a, make_run(tmp_path / "c", ROWS_C)])
    assert "Method / Policy" in mixed.columns


def test_runs_with_other_env_settings_never_share_a_row(tmp_path):
    # the same method at horizons 100 and 1000 (the row that once read "Runs 2"), a third
    # run at horizon 100 with another cut, and an eval run whose settings sit in
    # env_options (the training env's) with its own irrational fraction on top
    a = make_run(tmp_path / "h100", ROWS_A, end_factor=5)
    b = make_run(tmp_path / "h1000", ROWS_B, horizon=1000, end_factor=5)
    c = make_run(tmp_path / "cut", ROWS_B, end_factor=11)
    d = make_run(tmp_path / "eval", ROWS_B, horizon=100, irrational_fraction=0.5,
                 env_options={"end_factor": 5, "num_agents": 4, "irrational_fraction": 0.3,
                              "life_cap": 400})
    t = drive_table([a, b, c, d])
    assert len(t) == 4 and t["Runs"].tolist() == [1, 1, 1, 1]
    assert t["Horizon"].tolist() == ["100", "1000", "100", "100"]
    assert t["Cut"].tolist() == ["500", "5000", "1100", "500"]
    assert t["Irrational"].tolist() == ["-", "-", "-", "0.5"]
    assert t["Life cap"].tolist() == ["-", "-", "-", "400"]
    assert "Agents" not in t.columns  # shared by every row: named in the note instead
    s = drive_summary([a, b, c, d])
    assert "agents 4" in summary_note(s) and "horizon" not in summary_note(s)
    # runs that agree on every setting still share a row
    e = make_run(tmp_path / "h100-again", ROWS_B, end_factor=5)
    t = drive_table([a, b, e])
    assert t["Runs"].tolist() == [2, 1] and t["Horizon"].tolist() == ["100", "1000"]
    # one training run evaluated from latest.pt and from the validation-picked one is one
    # seed twice, not two seeds: two rows
    f = make_run(tmp_path / "latest", ROWS_A, end_factor=5, checkpoint="latest")
    g = make_run(tmp_path / "best", ROWS_B, end_factor=5, checkpoint="best")
    t = drive_table([f, g])
    assert t["Runs"].tolist() == [1, 1] and t["Checkpoint"].tolist() == ["latest", "best"]
    # the same policy acting with sampled actions and with its mean action: two rows
    h = make_run(tmp_path / "sampled", ROWS_A, end_factor=5, deterministic=False)
    k = make_run(tmp_path / "mean", ROWS_B, end_factor=5, deterministic=True)
    t = drive_table([h, k])
    assert t["Runs"].tolist() == [1, 1] and t["Actions"].tolist() == ["sample", "mean"]
    # ended agents taken out at once (recorded 0, or not recorded: runs before the option)
    # and kept 25 decisions: two rows; the first two are one
    m = make_run(tmp_path / "delay0", ROWS_A, end_factor=5, deterministic=False,
                 env={"delay_done": 0})
    n = make_run(tmp_path / "delay25", ROWS_B, end_factor=5, deterministic=False,
                 env={"delay_done": 25})
    t = drive_table([h, m, n])
    assert t["Runs"].tolist() == [2, 1] and t["Delay done"].tolist() == ["0", "25"]
    # rollouts beside 20 SUMO-driven vehicles and beside none (recorded 0, or not recorded:
    # before the option) are two rows
    q = make_run(tmp_path / "bg0", ROWS_A, end_factor=5, background_vehicles=0)
    r = make_run(tmp_path / "bg20", ROWS_B, end_factor=5, background_vehicles=20)
    t = drive_table([a, q, r])
    assert t["Runs"].tolist() == [2, 1] and t["Background"].tolist() == ["0", "20"]


def test_noise_lines_compare_episode_noise_with_seed_spread(runs, tmp_path):
    per_run, summary = drive_runs_frame(runs), drive_summary(runs)
    # run A's success per episode 0.25 and 1.0: standard error std / sqrt(2) = 0.375
    assert per_run["success_rate_se"].iloc[0] == pytest.approx(0.375)
    assert per_run["success_rate_se"].iloc[1:].isna().all()  # one episode: undefined
    lines = noise_lines(per_run, summary)
    # runs of 2, 1 and 1 episodes from seed 0: not the same evaluation episodes
    assert lines[0] == ("Evaluation episodes differ between runs: seed 0 x 2 episodes "
                        "(1 runs); seed 0 x 1 episodes (2 runs).")
    spread = abs(RUN_A["success_rate"] - RUN_B["success_rate"]) / math.sqrt(2)
    assert f"Success Rate 0.375 vs {spread:.3f} ({0.375 / spread:.2f} x)" in lines[1]
    same = [make_run(tmp_path / f"s{k}", ROWS_A) for k in range(2)]
    assert noise_lines(drive_runs_frame(same), drive_summary(same))[0] == \
        "Evaluation episodes: 2 per run, env seeds 0 to 1, the same in every run."


def test_csv_is_numeric(runs):
    frame = pd.read_csv(io.StringIO(summary_to_csv(drive_summary(runs))))
    assert frame["Episode Return mean"].iloc[0] == pytest.approx(80.0)
    assert frame["Episode Return std"].iloc[0] == pytest.approx(math.sqrt(200))
    assert frame["Episode Return ci95"].iloc[0] == pytest.approx(T1 * math.sqrt(200) / math.sqrt(2))
    assert math.isnan(frame["Episode Return ci95"].iloc[1])  # a single run
    assert frame["Runs"].tolist() == [2, 1]


def test_runs_frame_keeps_status(tmp_path):
    p = make_run(tmp_path / "r", ROWS_B, status="interrupted")
    f = drive_runs_frame([p])
    assert f["status"].iloc[0] == "interrupted" and f["episodes"].iloc[0] == 1


# ---- errors -----------------------------------------------------------------------------
def test_errors_are_run_dir_errors(tmp_path):
    with pytest.raises(RunDirError, match="not a run directory"):
        drive_table([tmp_path / "missing"])
    (tmp_path / "plain").mkdir()
    with pytest.raises(RunDirError, match="no run.json"):
        drive_table([tmp_path / "plain"])
    (tmp_path / "corrupt").mkdir()
    (tmp_path / "corrupt" / "run.json").write_text("{not json")
    with pytest.raises(RunDirError, match="corrupt"):
        drive_table([tmp_path / "corrupt"])
    with pytest.raises(RunDirError, match="no episodes.csv"):
        drive_table([make_run(tmp_path / "empty", [], status="running")])
    with pytest.raises(RunDirError, match="not a drive run"):
        drive_table([make_run(tmp_path / "nav", ROWS_A, world="nav")])
    bad = make_run(tmp_path / "bad", [row(0, "a", "exploded", 1.0, 1.0)])
    with pytest.raises(RunDirError, match="unknown outcome"):
        drive_table([bad])
    text = make_run(tmp_path / "text", [row(0, "a", "success", "lots", 1.0)])
    with pytest.raises(RunDirError, match="non-numeric"):
        drive_table([text])
    nohz = make_run(tmp_path / "nohz", ROWS_A)
    meta = json.loads((nohz / "run.json").read_text())
    del meta["config"]["horizon"]
    (nohz / "run.json").write_text(json.dumps(meta))
    with pytest.raises(RunDirError, match="horizon"):
        drive_table([nohz])
    header_only = make_run(tmp_path / "hdr", [])
    (header_only / "episodes.csv").write_text(",".join(ROWS_A[0]) + "\n")
    with pytest.raises(RunDirError, match="no episodes yet"):
        drive_table([header_only])


# ---- CLI --------------------------------------------------------------------------------


def test_cli_prints_and_writes(oih_inprocess, runs, tmp_path):
    code, out, _ = oih_inprocess("report", "drive", *runs)
    assert code == 0 and "80.00 ± 127.06" in out
    md, csv = tmp_path / "t.md", tmp_path / "t.csv"
    code, out, _ = oih_inprocess("report", "drive", *runs, "--out", md)
    assert code == 0 and md.read_text() == out
    code, _, _ = oih_inprocess("report", "drive", *runs, "--out", csv)
    assert code == 0 and pd.read_csv(csv)["Runs"].tolist() == [2, 1]


def test_cli_warns_about_unfinished_runs(oih_inprocess, tmp_path):
    p = make_run(tmp_path / "r", ROWS_B, status="running")
    code, _, err = oih_inprocess("report", "drive", p)
    assert code == 0 and "warning" in err and "running" in err


@pytest.mark.parametrize("case", ["missing", "corrupt", "suffix"])
def test_cli_errors_one_line_exit_2(oih_inprocess, case, runs, tmp_path):
    args = {"missing": [tmp_path / "nope"],
            "corrupt": [tmp_path / "corrupt"],
            "suffix": [runs[0], "--out", tmp_path / "t.txt"]}[case]
    (tmp_path / "corrupt").mkdir()
    (tmp_path / "corrupt" / "run.json").write_text("[1, 2")
    code, out, err = oih_inprocess("report", "drive", *args)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    if case == "suffix":
        assert ".md" in err and ".csv" in err and not (tmp_path / "t.txt").exists()


def trained_eval(root, name, rows, *, method="ippo", seed=0, inside=True, emotion="off",
                 evaluated=None, **train):
    """A training run ROOT/NAME (config `train`) and its evaluation at `emotion`, in
    NAME/eval/EMOTION (`inside`) or beside it, recording the training run as its source
    (and the eval config's `evaluated` keys)."""
    cfg = {"scenario": "t-intersection", "method": method, "seed": seed, "steps": 1000,
           "batch_size": 2048, "reward": "default", "ppo": {"lr": 3e-4},
           "nepo": {"mi_coef": 0.1}, **train}
    if not (root / name / "run.json").exists():
        source = RunDir.create(root / name, world="drive", command="drive train",
                               config=cfg, seed=seed)
        source.set_status("complete")
    where = root / name / "eval" / emotion if inside else root / f"{name}-eval"
    ev = RunDir.create(where, world="drive", command="drive eval", seed=10000,
                       config=dict(scenario="t-intersection", method=method, emotion=emotion,
                                   horizon=HORIZON, num_agents=4, source_run=str(root / name),
                                   train_seed=seed, **(evaluated or {})))
    ev.append_rows("episodes.csv", rows)
    ev.set_status("complete")
    return where


def test_a_noisy_eval_that_does_not_record_its_emotion_model_ran_that_days_default(tmp_path):
    # stall became the default on STALL_SINCE; an eval with emotion off has no model
    runs = [make_run(tmp_path / "off", ROWS_A), make_run(tmp_path / "old", ROWS_A, emotion="act"),
            make_run(tmp_path / "new", ROWS_A, emotion="act"),
            make_run(tmp_path / "named", ROWS_A, emotion="act", emotion_model="peak-drop")]
    for name, when in (("old", "2026-12-16T16:33:27+00:00"), ("new", STALL_SINCE)):
        run = RunDir.open(tmp_path / name)
        run.meta["created"] = when
        (tmp_path / name / "run.json").write_text(json.dumps(run.meta))
    t = drive_table(runs)
    # the unrecorded old run and the one naming peak-drop share a row
    assert dict(zip(t["Emotion model"], t["Runs"], strict=True)) == {"-": 1, "peak-drop": 2,
                                                                      "stall": 1}


def test_runs_trained_differently_never_share_a_row(tmp_path):
    # two seeds of one setting, a third trained on bigger batches
    a = trained_eval(tmp_path, "a", ROWS_A)
    b = trained_eval(tmp_path, "b", ROWS_B, seed=1)
    c = trained_eval(tmp_path, "c", ROWS_B, batch_size=16384)
    t = drive_table([a, b, c])
    assert t["Training"].tolist() == ["batch 2048", "batch 16384"]
    assert t["Runs"].tolist() == [2, 1]
    # nothing differs: one row, no Training column, and the note does not mention it
    s = drive_summary([a, b])
    assert s["runs"].tolist() == [2] and "Training" not in format_summary(s).columns
    assert "training" not in summary_note(s)
    # a run recorded before an option existed did what its legacy value says: respawns at
    # any free slot, ended agents out at once, no KL penalty; it shares their row
    d = trained_eval(tmp_path, "d", ROWS_B, seed=2, respawn_slots="any", delay_done=0,
                     ppo={"lr": 3e-4, "kl_coef": 0.0, "kl_target": 0.01})
    assert drive_summary([a, b, d])["runs"].tolist() == [3]
    # the budget is a training setting too; an evaluation found beside (not in) its
    # training run is matched through its recorded source
    e = trained_eval(tmp_path, "e", ROWS_B, seed=3, steps=3000, inside=False)
    assert drive_table([a, e])["Training"].tolist() == ["steps 1000", "steps 3000"]
    # one whose training run is gone is not pooled with those whose settings are known
    f = trained_eval(tmp_path, "f", ROWS_B, seed=4)
    (tmp_path / "f" / "run.json").unlink()
    assert drive_table([a, f])["Training"].tolist() == ["-", "training run not found"]


def test_method_settings_split_only_their_own_method(tmp_path):
    # nepo runs differing in NePO's MI coefficient are two rows, named by it; ippo runs
    # recording other (unused) NePO settings, and ippo-shaped's own reward, split nothing
    runs = [trained_eval(tmp_path, "n1", ROWS_A, method="nepo"),
            trained_eval(tmp_path, "n2", ROWS_B, method="nepo", seed=1,
                         nepo={"mi_coef": 0.2}),
            trained_eval(tmp_path, "i1", ROWS_A),
            trained_eval(tmp_path, "i2", ROWS_B, seed=1, nepo={"mi_coef": 0.5}),
            trained_eval(tmp_path, "s1", ROWS_B, method="ippo-shaped", reward="shaped")]
    t = drive_table(runs)
    assert t["Method"].tolist() == ["nepo (MI coef 0.1)", "nepo (MI coef 0.2)", "ippo",
                                    "ippo-shaped"]
    assert t["Runs"].tolist() == [1, 1, 2, 1] and "Training" not in t.columns
    # a NePO run recorded before the MI marginal was an option estimated the conditional
    # MI: it shares a row with the conditional runs, not with the shuffled ablation
    ablation = [trained_eval(tmp_path, f"m{k}", ROWS_B, method="nepo", seed=k,
                             nepo={"mi_coef": 0.1, "marginal": m})
                for k, m in enumerate(("conditional", "shuffled"))]
    t = drive_table([runs[0], *ablation])
    assert t["Method"].tolist() == ["nepo (MI marginal conditional)",
                                    "nepo (MI marginal shuffled)"]
    assert t["Runs"].tolist() == [2, 1]
    # a training run in the eval's parent folder that is another seed is not its source
    g = trained_eval(tmp_path, "g", ROWS_B, seed=5)
    moved = RunDir.open(g)
    moved.meta["config"]["train_seed"] = 6
    (g / "run.json").write_text(json.dumps(moved.meta))
    assert drive_table([runs[2], g])["Training"].tolist() == ["-", "training run not found"]


def test_precisions_make_rows_and_a_run_that_does_not_record_one_trained_in_float32(tmp_path):
    runs = [trained_eval(tmp_path, "old", ROWS_A),  # before --precision: float32
            trained_eval(tmp_path, "f", ROWS_B, seed=1, ppo={"lr": 3e-4, "precision": "fp32"}),
            trained_eval(tmp_path, "b", ROWS_B, seed=2, ppo={"lr": 3e-4, "precision": "bf16"})]
    t = drive_table(runs)
    assert t["Training"].tolist() == ["precision fp32", "precision bf16"]
    assert t["Runs"].tolist() == [2, 1]


def test_budget_numbers_and_moot_settings(tmp_path):
    # the latest checkpoint of a run still training is a smaller budget than the run's;
    # a validation-picked one is the run's budget whatever update it was taken from
    a = trained_eval(tmp_path, "a", ROWS_A, evaluated={"checkpoint_steps": 1003})
    b = trained_eval(tmp_path, "b", ROWS_B, seed=1, evaluated={"checkpoint_steps": 600})
    c = [trained_eval(tmp_path, f"c{k}", ROWS_B, seed=2 + k,
                      evaluated={"checkpoint_steps": 300 * (k + 1), "checkpoint": "best"})
         for k in range(2)]
    t = drive_table([a, b])
    assert t["Training"].tolist() == ["steps 1000", "steps 600"]
    assert drive_summary(c)["runs"].tolist() == [2]
    # 0 and 0.0 are one value; KL's target is moot without a KL penalty, the clipping rule
    # without clipping; NePO ignores the central critic
    d = trained_eval(tmp_path, "d", ROWS_B, seed=3, ppo={"lr": 3e-4, "kl_coef": 0,
                                                          "kl_target": 0.05,
                                                          "max_grad_norm": 0.0})
    e = trained_eval(tmp_path, "e", ROWS_B, seed=4, ppo={"lr": 3e-4, "kl_coef": 0.0,
                                                          "max_grad_norm": 0,
                                                          "grad_clip": "separate"})
    f = trained_eval(tmp_path, "f", ROWS_B, seed=5, ppo={"lr": 3e-4, "max_grad_norm": 0,
                                                          "grad_clip": "joint"})
    assert drive_summary([d, e, f])["runs"].tolist() == [3]
    g = [trained_eval(tmp_path, f"n{k}", ROWS_B, method="nepo", seed=k, central_critic=k == 1)
         for k in range(2)]
    assert drive_table(g)["Method"].tolist() == ["nepo"]
    # a recorded training config (evaluations record it) wins over the run's run.json,
    # which a resume rewrites
    h = trained_eval(tmp_path, "h", ROWS_B, seed=6, evaluated={"training": {
        "method": "ippo", "steps": 1000, "batch_size": 2048, "reward": "default",
        "ppo": {"lr": 3e-4}, "nepo": {"mi_coef": 0.1}}}, batch_size=512)
    assert drive_summary([a, h])["runs"].tolist() == [2]
    # an evaluation that recorded them (every field, today's defaults filled in) and one
    # recorded before, of one training run, agree, in either order; so do a run.json
    # without max_grad_norm (the trainer's default, 0.5) and one that states it
    recorded = {**RunDir.open(tmp_path / "a").config, "ppo": {"lr": 3e-4, "max_grad_norm": 0.5},
                "lcf_gradient": "cross-fit", "central_critic": False, "hidden": [256, 256]}
    k = trained_eval(tmp_path, "a", ROWS_B, emotion="act",
                     evaluated={"training": recorded, "checkpoint_steps": 1003})
    for order in ([a, k], [k, a]):
        assert set(drive_runs_frame(order)["training"]) == {"-"}


def test_claims_test_each_variant_within_one_training_setting(tmp_path):
    from reports.claims import check_claims, verdict_lines

    # NePO at two MI coefficients, two seeds each, and IPPO; every run also evaluated under
    # act noise, and a second IPPO pair trained on bigger batches
    success = {("nepo", 0.1): [0.9, 0.8], ("nepo", 0.2): [0.3, 0.2], ("ippo", 0.1): [0.5, 0.4]}
    dirs = []
    for (method, coef), values in success.items():
        for seed, value in enumerate(values):
            name = f"{method}-{coef}-s{seed}"
            # under act noise each run loses seed + 1 successes (of 10)
            for emotion, lost in (("off", 0), ("act", seed + 1)):
                n_ok = round(value * 10) - lost
                rows_ = [row(0, f"a{k}", "success" if k < n_ok else "crash", 1.0 + k, 30.0)
                         for k in range(10)]
                dirs.append(trained_eval(tmp_path, name, rows_, method=method,
                                         seed=seed, emotion=emotion, nepo={"mi_coef": coef}))
    for seed in range(2):
        dirs.append(trained_eval(tmp_path, f"big-s{seed}", ROWS_B, seed=seed,
                                 batch_size=16384))
    per_run = drive_runs_frame(dirs)
    assert set(per_run["method"]) == {"nepo (MI coef 0.1)", "nepo (MI coef 0.2)", "ippo"}
    assert set(per_run["method_name"]) == {"nepo", "ippo"}
    entry = {"source": "s", "match": {"emotion": "off"},
             "claims": [{"metric": "success_rate", "a": "nepo", "direction": "greater",
                         "b": "ippo"},
                        {"metric": "success_rate", "a": "nepo", "direction": "less",
                         "b": "ippo", "degradation": "act"}]}
    level = [v for v in check_claims(per_run, entry) if v.claim.degradation is None]
    # each variant against IPPO at batch 2048; IPPO at 16384 has no NePO to face
    assert [(v.names, v.where["training"], len(v.a), len(v.b)) for v in level] == [
        (("nepo (MI coef 0.1)", "ippo"), "batch 2048", 2, 2),
        (("nepo (MI coef 0.2)", "ippo"), "batch 2048", 2, 2),
        (("nepo", "ippo"), "batch 16384", 0, 2)]
    assert level[0].a == pytest.approx([0.9, 0.8]) and level[1].a == pytest.approx([0.3, 0.2])
    assert "too few seeds: nepo has 0 (of nepo 0, of ippo 2)" in level[2].why_not
    # table 6.3's change pairs each training run's act and off evaluations (the same here)
    change = [v for v in check_claims(per_run, entry) if v.claim.degradation]
    assert [v.names for v in change][:2] == [("nepo (MI coef 0.1)", "ippo"),
                                             ("nepo (MI coef 0.2)", "ippo")]
    # (act minus off of the same training run: -0.1 for seed 0, -0.2 for seed 1)
    assert change[0].a == pytest.approx([-0.1, -0.2])
    assert change[1].b == pytest.approx([-0.1, -0.2])
    lines = verdict_lines("t", per_run, {"t": entry})
    assert any(line.startswith("- Success Rate: nepo (MI coef 0.2) > ippo [training batch 2048]")
               for line in lines)


def test_the_committed_records_pool_their_seeds_and_only_them():
    # the results page's records: two sweeps of other training settings and one run
    # trained with crashed cars left on the road. Every row holds runs of one sweep, and
    # each sweep's row holds every seed of its method that has that evaluation
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "docs" / "results"
    folders = ["drive-records", "drive-records-any", "drive-delay-records"]
    evals = sorted(p for f in folders for p in (root / f).glob("*/eval/*")
                   if (p / "episodes.csv").is_file())
    if not evals:
        pytest.skip("no committed drive records")
    per_run = drive_runs_frame(evals)
    per_run["folder"] = [Path(p).parents[2].name for p in per_run["path"]]
    per_run["eval"] = [Path(p).name for p in per_run["path"]]
    keys = [c for c in per_run.columns if c in
            ("scenario", "method", "emotion", "horizon", "cut", "agents", "irrational",
             "life_cap", "respawn", "delay_done", "emotion_model", "checkpoint", "actions",
             "training")]
    for _, group in per_run.groupby(keys, dropna=False):
        assert group["folder"].nunique() == 1, group["path"].tolist()
    for (_, method, name), group in per_run.groupby(["folder", "method", "eval"]):
        rows = group.groupby(keys, dropna=False).size()
        assert len(rows) == 1, (method, name, rows)
    labels = per_run.groupby("folder")["training"].agg(set)
    assert all(len(v) == 1 for v in labels) and len(set().union(*labels)) == len(labels)
    assert "batch 2048" in next(iter(labels["drive-records-any"]))


def test_evals_of_one_policy_pair_however_its_path_was_typed(tmp_path, monkeypatch):
    """Table 6.3's changes pair the noisy and the emotion-off evaluation of one training run
    by that run, recorded as typed: relative (eval off), through a symlinked sweep root
    (eval act, as the noise preset is run) or absolute (an evaluation beside its run)."""
    from reports.claims import check_claims

    monkeypatch.chdir(tmp_path)
    root, link = tmp_path / "root", tmp_path / "root-noise"
    link.mkdir()
    dirs = []
    for seed, method in enumerate(("ippo", "ippo", "nepo", "nepo")):
        name = f"{method}-s{seed}"
        for emotion, lost, where in (("off", 0, Path("root")), ("act", seed + 1, link)):
            rows_ = [row(0, f"a{k}", "success" if k < 8 - lost else "crash", 1.0, 30.0)
                     for k in range(10)]
            if where == link and not (link / name).exists():
                (link / name).symlink_to(root / name)
            dirs.append(trained_eval(where, name, rows_, method=method, seed=seed,
                                     emotion=emotion))
    beside = trained_eval(tmp_path.resolve() / "root", "nepo-s2", ROWS_A, method="nepo",
                          seed=2, inside=False, emotion="obs")
    per_run = drive_runs_frame(dirs + [beside])
    sources = per_run.groupby("source")["emotion"].apply(sorted).to_dict()
    assert sources == {str((root / f"{m}-s{s}").resolve()):
                       sorted(["act", "off"] + (["obs"] if s == 2 else []))
                       for s, m in enumerate(("ippo", "ippo", "nepo", "nepo"))}
    entry = {"source": "s", "match": {}, "claims": [
        {"metric": "success_rate", "a": "nepo", "direction": "less", "b": "ippo",
         "degradation": "act"}]}
    (v,) = check_claims(per_run, entry)
    assert v.a == pytest.approx([-0.3, -0.4]) and v.b == pytest.approx([-0.1, -0.2])


def test_a_row_holding_two_evaluations_of_one_policy_is_flagged(tmp_path, runs):
    # eval/off and a re-evaluation beside it of the same training run, and another seed:
    # three runs, two policies; the note says the row's interval is not over seeds
    a = trained_eval(tmp_path, "a-train", ROWS_A)
    again = trained_eval(tmp_path, "a-train", ROWS_B, inside=False)
    b = trained_eval(tmp_path, "b-train", ROWS_B, seed=1)
    summary = drive_summary([a, again, b])
    assert summary["runs"].tolist() == [3] and summary["policies"].tolist() == [2]
    assert "t-intersection / ippo / off (3 evaluations of 2 policies)" in summary_note(summary)
    # distinct seeds, and runs that evaluate no training run (rollouts), are not flagged
    assert "Warning" not in summary_note(drive_summary([a, b]))
    assert drive_summary(runs)["policies"].tolist() == drive_summary(runs)["runs"].tolist()
    assert "Warning" not in summary_note(drive_summary(runs))
