"""Nav tables and `oih report nav` on hand-made run directories: mean ± std over runs, the
undefined cells, the nav run loader's errors, and the same numbers in `oih report table`."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from reports.nav_tables import nav_result_table, nav_runs_frame, nav_tables
from reports.records import RunDir, RunDirError
from reports.result_table import MISSING
from reports.runs import load_nav_run


def nav_run(path, episodes, *, method="gve", split="test", rooms=("bathroom",),
            status="complete", world="nav", starts="uniform"):
    """`episodes`: (room_type, success, spl, shortest_path) per episode; `starts` None
    writes a run.json from before the start rule was recorded."""
    env = {"split": split, "setup": 1, "rooms": list(rooms)}
    if starts is not None:
        env["start_rule"] = starts
    run = RunDir.create(path, world=world, command="nav eval", seed=0,
                        config={"method": method, "env": env})
    run.append_rows("episodes.csv", [
        {"episode": i, "room_type": room, "scene": 26, "target": "towel", "success": s,
         "steps": 9, "shortest_path": length, "spl": spl}
        for i, (room, s, spl, length) in enumerate(episodes)])
    if status != "running":
        run.set_status(status)
    return path


@pytest.fixture
def runs(tmp_path):
    # gve, two runs: SPL 25 and 75, SR 50 and 100 (percent); only the first has a long
    # episode (L* >= 5)
    a = nav_run(tmp_path / "a", [("bathroom", 1, 0.5, 6), ("kitchen", 0, 0.0, 2)],
                rooms=("bathroom", "kitchen"))
    b = nav_run(tmp_path / "b", [("bathroom", 1, 0.5, 2), ("bathroom", 1, 1.0, 3)],
                rooms=("bathroom", "kitchen"))
    # a3c, one run, short episodes only: SPL>5 and SR>5 are undefined
    c = nav_run(tmp_path / "c", [("bathroom", 0, 0.0, 2)], method="a3c",
                rooms=("bathroom", "kitchen"))
    return [a, b, c]


def test_summary_is_mean_and_sample_std_over_runs(runs):
    summary, rooms = nav_tables(runs)
    gve = summary[summary.method == "gve"].iloc[0]
    assert gve["runs"] == 2 and gve["rooms"] == "bathroom+kitchen"
    assert gve["SPL"] == "50.00 ± 35.36"  # 25 and 75: std(ddof=1) = 35.36
    assert gve["SR"] == "75.00 ± 35.36"
    assert gve["SPL>5"] == "50.00" and gve["SR>5"] == "100.00"  # run b has no long episode:
    # left out, not counted as a zero
    a3c = summary[summary.method == "a3c"].iloc[0]
    assert a3c["SPL"] == "0.00" and a3c["SPL>5"] == MISSING and a3c["SR>5"] == MISSING
    # per room: gve's bathroom over both runs; a3c ran no kitchen episode
    assert list(rooms.columns) == ["method", "split", "setup", "starts", "bathroom", "kitchen"]
    gve_rooms = rooms[rooms.method == "gve"].iloc[0]
    assert gve_rooms["bathroom"] == "62.50 ± 17.68 / 100.00 ± 0.00"  # SPL 50, 75; SR 100
    assert gve_rooms["kitchen"] == "0.00 / 0.00"
    assert rooms[rooms.method == "a3c"].iloc[0]["kitchen"] == MISSING


def test_runs_of_other_start_rules_are_never_averaged_together(tmp_path):
    # the same method, split, setup and rooms: only the fixed list's start rule differs; a
    # run.json without the rule predates it, when every start was far
    uniform = nav_run(tmp_path / "u", [("bathroom", 1, 1.0, 1)])
    far = nav_run(tmp_path / "f", [("bathroom", 0, 0.0, 6)], starts="far")
    legacy = nav_run(tmp_path / "l", [("bathroom", 1, 0.5, 6)], starts=None)
    summary, rooms = nav_tables([uniform, far, legacy])
    assert summary["starts"].tolist() == ["uniform", "far"]
    assert summary["runs"].tolist() == [1, 2]
    assert summary["SR"].tolist() == ["100.00", "50.00 ± 70.71"]
    assert rooms["starts"].tolist() == ["uniform", "far"]


T1 = 12.706204736174698  # t_{0.975} with 1 degree of freedom (two runs)


def test_result_table_has_the_same_cells(runs):
    summary, _ = nav_tables(runs)
    text, _ = nav_result_table(runs).cells()
    # the same means; `oih report table` shows the 95 % t-interval where `report nav` the std
    for metric in ("SPL", "SR", "SPL>5", "SR>5"):
        assert [c.split(" ±")[0] for c in text[metric]] == \
            [c.split(" ±")[0] for c in summary[metric]]
    # SPL 25 and 75: std 25 * sqrt(2), half-width t * std / sqrt(2)
    assert text["SPL"].tolist()[0] == f"50.00 ± {T1 * 25:.2f}"


def test_loader_errors(tmp_path):
    with pytest.raises(RunDirError, match="'drive' run, not a nav run"):
        load_nav_run(nav_run(tmp_path / "d", [("bathroom", 1, 1.0, 3)], world="drive"))
    bad = nav_run(tmp_path / "bad", [("bathroom", 1, 1.0, 3)])
    pd.read_csv(bad / "episodes.csv").drop(columns=["spl"]).to_csv(bad / "episodes.csv",
                                                                    index=False)
    with pytest.raises(RunDirError, match="lacks columns spl"):
        load_nav_run(bad)


def test_cli_prints_warns_and_writes_csv(oih_inprocess, runs, tmp_path):
    unfinished = nav_run(tmp_path / "u", [("bathroom", 1, 1.0, 3)], method="savn",
                         status="interrupted")
    out = tmp_path / "t.csv"
    code, stdout, err = oih_inprocess("report", "nav", *runs, unfinished, "--out", out)
    assert code == 0, err
    assert "Per room type, SPL / SR (%)" in stdout and "50.00 ± 35.36" in stdout
    assert "warning" in err and "interrupted" in err and str(unfinished) in err
    table = pd.read_csv(out)
    assert table["method"].tolist() == ["gve", "a3c", "savn"]
    assert table["bathroom"].tolist()[0] == "62.50 ± 17.68 / 100.00 ± 0.00"
    code, stdout, err = oih_inprocess("report", "nav", runs[0], "--out", tmp_path / "t.tex")
    assert code == 2 and stdout == "" and err.startswith("error: ")
    assert ".md" in err and ".csv" in err and not (tmp_path / "t.tex").exists()


def test_table_4_1_orderings_are_tested_on_the_per_seed_values(tmp_path):
    """Three seeds each, 10 episodes a run, all rooms: a3c's SR 50/60/70 % against random's
    10/0/10 % holds; gve's 40/50/60 % against a3c's does not; the methods the runs lack are
    not tested, and they leave the Holm family."""
    from scipy import stats

    from reports.page import result_tables
    from reports.runs import find_runs

    rooms = ("bathroom", "bedroom", "kitchen", "living_room")
    sr = {"random": [1, 0, 1], "a3c": [5, 6, 7], "gve": [4, 5, 6]}
    for method, wins in sr.items():
        for seed, k in enumerate(wins):
            nav_run(tmp_path / f"{method}-s{seed}",
                    [(rooms[i % 4], int(i < k), 0.5 * (i < k), 6) for i in range(10)],
                    method=method, rooms=rooms)
    # setup 2 runs of a3c that would make gve > a3c hold if they were pooled with setup 1's
    for seed in range(3):
        run = nav_run(tmp_path / f"a3c-setup2-s{seed}", [(rooms[i % 4], 0, 0.0, 6)
                                                         for i in range(10)], method="a3c",
                      rooms=rooms)
        cfg = json.loads((run / "run.json").read_text())
        cfg["config"]["env"]["setup"] = 2
        (run / "run.json").write_text(json.dumps(cfg))
    ((world, table),) = result_tables(find_runs([tmp_path]), "table-4-1")
    assert world == "nav" and len(table.per_run) == 12
    lines = {ln.split(":")[0] + ":" + ln.split(":")[1]: ln for ln in table.verdicts}
    p = [stats.ttest_ind([50, 60, 70], [10, 0, 10], equal_var=False,
                         alternative="greater").pvalue,
         stats.ttest_ind([25, 30, 35], [5, 0, 5], equal_var=False,
                         alternative="greater").pvalue,
         stats.ttest_ind([40, 50, 60], [50, 60, 70], equal_var=False,
                         alternative="greater").pvalue,
         stats.ttest_ind([20, 25, 30], [25, 30, 35], equal_var=False,
                         alternative="greater").pvalue]
    assert f"p = {p[0]:.4f}, Holm p = {4 * p[0]:.4f}" in lines["- SR: a3c > random [setup 1]"]
    assert "holds" in lines["- SR: a3c > random [setup 1]"]
    assert "- SR: gve > a3c [setup 1]: does not hold" in lines["- SR: gve > a3c [setup 1]"]
    assert "[setup 2]: not tested (too few seeds: gve has 0 (of gve 0, of a3c 3)" in lines[
        "- SR: gve > a3c [setup 2]"]
    assert "not tested (too few seeds: savn has 0" in lines["- SR: savn > a3c [setup 1]"]
    # a driving table's claims are not tested on nav runs (and do not fail on them)
    ((_, drive_claims),) = result_tables(find_runs([tmp_path]), "table-6-1")
    assert drive_claims.verdicts == []
    assert "over the 4 tested claim(s)" in table.verdicts[0]


def nav_trained(root, name, episodes, *, method="a3c", budget="15minutes", envs=32,
                encoder=None, checkpoint="best", savn_steps=4, start_rule="uniform"):
    """A training run (run.json of `oih nav train`) holding its test evaluation at
    ROOT/NAME/eval/test, as a sweep writes them; returns the evaluation's folder."""
    rooms = ("bathroom", "bedroom", "kitchen", "living_room")
    train = RunDir.create(root / name, world="nav", command="nav train", seed=0,
                          config={"method": method, "budget": budget, "envs": envs,
                                  "algorithm": "a2c", "ppo_epochs": 4, "features": "map",
                                  "start_rule": start_rule,
                                  "hp": {"entropy": 0.01, "savn_steps": savn_steps}})
    train.set_status("complete", **({"cache": {"encoder": encoder}} if encoder else {}))
    path = nav_run(root / name / "eval" / "test", episodes, method=method, rooms=rooms)
    meta = json.loads((path / "run.json").read_text())
    meta["config"].update(checkpoint=checkpoint, train_run="elsewhere")
    (path / "run.json").write_text(json.dumps(meta))
    return path


def wins(k, n=10):
    rooms = ("bathroom", "bedroom", "kitchen", "living_room")
    return [(rooms[i % 4], int(i < k), 0.5 * (i < k), 6) for i in range(n)]


def test_runs_trained_or_evaluated_differently_are_never_seeds_of_one_row(tmp_path):
    """A3C after 15 minutes and after 600k frames are two rows; the settings a method never
    reads (PPO's with A2C, SAVN's without SAVN) and random's (it learns nothing) do not
    split rows; the encoder a run recorded does, and so does the checkpoint evaluated."""
    runs = [nav_trained(tmp_path, "a-15m-0", wins(5)), nav_trained(tmp_path, "a-15m-1", wins(7)),
            nav_trained(tmp_path, "a-600k-0", wins(1), budget="600000frames"),
            nav_trained(tmp_path, "r-0", wins(0), method="random", budget="1000episodes")]
    summary, _ = nav_tables(runs)
    assert summary[["method", "training", "runs", "SR"]].values.tolist() == [
        ["a3c", "budget 15minutes", 2, "60.00 ± 14.14"],
        ["a3c", "budget 600000frames", 1, "10.00"],
        ["random", "none (no learning)", 1, "0.00"]]
    assert "evaluation" not in summary.columns  # every run was evaluated alike
    # PPO's epochs differ, but A2C never reads them; SAVN's steps, but A3C has no SAVN
    for name, key, value in (("ppo", "ppo_epochs", 8), ("savn", "hp", {"savn_steps": 9})):
        run = nav_trained(tmp_path, f"a-{name}", wins(6))
        meta = json.loads((run.parent.parent / "run.json").read_text())
        meta["config"][key] = value if key != "hp" else {**meta["config"]["hp"], **value}
        (run.parent.parent / "run.json").write_text(json.dumps(meta))
        runs.append(run)
    summary, _ = nav_tables(runs)
    assert summary[summary.training == "budget 15minutes"].runs.tolist() == [4]
    # a run that recorded no encoder agrees with any; two recorded encoders differ
    summary, _ = nav_tables(runs + [nav_trained(tmp_path, "a-e1", wins(6), encoder="e1")])
    assert summary.runs.tolist() == [5, 1, 1]
    other = [nav_trained(tmp_path, "a-e2", wins(6), encoder="e2"),
             nav_trained(tmp_path, "a-latest", wins(6), checkpoint="latest")]
    summary, _ = nav_tables(runs + [tmp_path / "a-e1" / "eval" / "test"] + other)
    assert summary.runs.tolist() == [4, 1, 1, 1, 1, 1]
    assert summary.training.tolist()[3:5] == ["budget 15minutes, encoder e1",
                                              "budget 15minutes, encoder e2"]
    assert summary.evaluation.tolist()[5] == "checkpoint latest"


def test_random_is_the_baseline_of_every_budget_in_the_orderings(tmp_path):
    """a3c > random is tested once per a3c budget, each time on random's three seeds."""
    from scipy import stats

    from reports.claims import check_claims, thesis_claims
    from reports.nav_tables import nav_runs_frame

    runs = [nav_trained(tmp_path, f"r-{s}", wins(k), method="random", budget="1000episodes")
            for s, k in enumerate((1, 0, 1))]
    runs += [nav_trained(tmp_path, f"a-15m-{s}", wins(k)) for s, k in enumerate((5, 6, 7))]
    runs += [nav_trained(tmp_path, f"a-600k-{s}", wins(k), budget="600000frames")
             for s, k in enumerate((2, 3, 2))]
    verdicts = [v for v in check_claims(nav_runs_frame(runs), thesis_claims()["table-4-1"])
                if v.claim.metric == "SR" and v.claim.b == "random"]
    assert [v.where["training"] for v in verdicts] == ["budget 15minutes",
                                                       "budget 600000frames"]
    assert [v.b for v in verdicts] == [[10.0, 0.0, 10.0]] * 2
    expected = stats.ttest_ind([20, 30, 20], [10, 0, 10], equal_var=False,
                               alternative="greater").pvalue
    assert verdicts[1].a == [20.0, 30.0, 20.0] and verdicts[1].p == pytest.approx(expected)


def test_an_evaluation_whose_training_run_is_gone_is_a_group_of_its_own(tmp_path):
    """Not random, not a seed of the runs it cannot be compared with, and not a baseline."""
    from reports.claims import check_claims, thesis_claims
    from reports.nav_tables import nav_runs_frame

    runs = [nav_trained(tmp_path, f"a-{s}", wins(k)) for s, k in enumerate((5, 6, 7))]
    runs += [nav_trained(tmp_path, f"r-{s}", wins(k), method="random", budget="1000episodes")
             for s, k in enumerate((1, 0, 1))]
    orphan = nav_run(tmp_path / "moved", wins(5), method="a3c",
                     rooms=("bathroom", "bedroom", "kitchen", "living_room"))
    summary, _ = nav_tables([*runs, orphan])
    assert summary[["method", "training", "runs"]].values.tolist() == [
        ["a3c", "-", 3], ["random", "none (no learning)", 3],
        ["a3c", "training run not found", 1]]
    verdicts = [v for v in check_claims(nav_runs_frame([*runs, orphan]),
                                        thesis_claims()["table-4-1"])
                if v.claim.metric == "SR" and v.claim.b == "random"]
    assert [(v.where["training"], v.a) for v in verdicts] == [
        ("-", [50.0, 60.0, 70.0]), ("training run not found", [50.0])]
    assert verdicts[0].tested and not verdicts[1].tested  # one seed: too few


def test_a_methods_own_settings_name_a_variant_and_it_is_still_compared(tmp_path):
    """SAVN runs with 4 and 9 inner steps are two variants of SAVN, each tested against
    A3C (whose runs never read the setting); no context is left without A3C's runs."""
    from reports.claims import check_claims, thesis_claims
    from reports.nav_tables import nav_runs_frame

    runs = [nav_trained(tmp_path, f"a-{s}", wins(k)) for s, k in enumerate((5, 6, 7))]
    runs += [nav_trained(tmp_path, f"s4-{s}", wins(k), method="savn")
             for s, k in enumerate((6, 7, 8))]
    runs += [nav_trained(tmp_path, f"s9-{s}", wins(k), method="savn", savn_steps=9)
             for s, k in enumerate((2, 3, 2))]
    summary, _ = nav_tables(runs)
    assert summary.method.tolist() == ["a3c", "savn (hp.savn_steps 4)", "savn (hp.savn_steps 9)"]
    assert "training" not in summary.columns  # the shared settings agree
    verdicts = [v for v in check_claims(nav_runs_frame(runs), thesis_claims()["table-4-1"])
                if v.claim.metric == "SR" and v.claim.a == "savn" and v.claim.b == "a3c"]
    assert [(v.names[0], v.a, v.b) for v in verdicts] == [
        ("savn (hp.savn_steps 4)", [60.0, 70.0, 80.0], [50.0, 60.0, 70.0]),
        ("savn (hp.savn_steps 9)", [20.0, 30.0, 20.0], [50.0, 60.0, 70.0])]
    assert all(v.tested for v in verdicts)


def test_random_joins_only_the_contexts_learned_runs_have(tmp_path):
    """a3c after 15 minutes from best.pt and after 600k frames from latest.pt: two contexts
    (budget x checkpoint), not four, and random's seeds stand in each once; a policy
    trained on far starts is no seed of one trained on uniform starts."""
    from reports.claims import check_claims, thesis_claims
    from reports.nav_tables import nav_runs_frame

    runs = [nav_trained(tmp_path, f"r-{s}", wins(k), method="random", budget="1000episodes")
            for s, k in enumerate((1, 0, 1))]
    runs += [nav_trained(tmp_path, f"a-15m-{s}", wins(k)) for s, k in enumerate((5, 6, 7))]
    runs += [nav_trained(tmp_path, f"a-600k-{s}", wins(k), budget="600000frames",
                         checkpoint="latest") for s, k in enumerate((2, 3, 2))]
    verdicts = [v for v in check_claims(nav_runs_frame(runs), thesis_claims()["table-4-1"])
                if v.claim.metric == "SR" and v.claim.b == "random"]
    assert [(v.where["training"], v.where["evaluation"]) for v in verdicts] == [
        ("budget 15minutes", "checkpoint best"), ("budget 600000frames", "checkpoint latest")]
    assert all(v.tested and v.b == [10.0, 0.0, 10.0] for v in verdicts)
    far = nav_trained(tmp_path, "a-far", wins(9), start_rule="far")
    summary, _ = nav_tables([*runs[3:6], far])
    assert summary.training.tolist() == ["train starts uniform", "train starts far"]


def test_the_committed_nav_records_pool_their_seeds_and_only_them():
    """The results pages' records: sweeps of other budgets, env counts and encoders. Each
    learned row of one table over all of them holds the runs of one sweep folder, all the
    seeds that folder has of its method; random, which learns nothing, pools its seeds."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "docs" / "results"
    evals = sorted(p for f in root.glob("nav-records*") for p in f.glob("*/eval/test")
                   if (p / "episodes.csv").is_file())
    if not evals:
        pytest.skip("no committed nav records")
    per_run = nav_runs_frame(evals)
    per_run["folder"] = [Path(p).parents[2].name for p in per_run["source"]]
    learned = per_run[per_run.method != "random"]
    keys = ["method", "split", "setup", "starts", "rooms", "training", "evaluation"]
    for _, group in learned.groupby(keys):
        assert group["folder"].nunique() == 1, group["source"].tolist()
    for (_folder, _method), group in learned.groupby(["folder", "method"]):
        assert group.groupby(keys).ngroups == 1, group["source"].tolist()
    assert set(per_run[per_run.method == "random"].training) == {""}


def test_the_subgoal_interval_is_ours_int_s_own_setting_only():
    """`hp.subgoal_interval` changes what foresi-int learns and nothing else: two foresi-int
    runs that differ in it are variants, a foresi run's value is moot (no variant, and the
    thesis' protocol still matches it)."""
    from reports.nav_settings import training_settings

    def own(method, interval):
        config = {"method": method, "hp": {"sigma2_max": 0.9, "subgoal_interval": interval}}
        shared, mine = training_settings(config, {})
        assert "hp.subgoal_interval" not in shared
        return mine

    assert own("foresi-int", 3) == {"hp.sigma2_max": "0.9", "hp.subgoal_interval": "3"}
    assert own("foresi-int", 3) != own("foresi-int", 5)
    assert own("foresi", 3) == own("foresi", 5) == {"hp.sigma2_max": "0.9"}
    assert own("a3c", 3) == {}
