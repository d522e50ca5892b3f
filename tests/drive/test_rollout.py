"""Reference-policy rollouts: regression figures, run directories, the CLI and bad input."""

import json

import numpy as np
import pandas as pd
import pytest

from algos.drive.rollout import RolloutConfig, run_drive_rollout
from reports.metrics import run_metrics
from reports.records import RunDir
from sumo_nets.scenarios import SCENARIOS

# cut at 1200: a spawn at the horizon keeps the full per-agent life cap of 1000 decisions
OPTS = {"horizon": 200, "end_factor": 6}


@pytest.fixture(scope="module")
def rollouts(tmp_path_factory):
    root = tmp_path_factory.mktemp("rollouts")
    out = {}
    for scenario in SCENARIOS:
        for policy in ("sumo", "random"):
            run = run_drive_rollout(RolloutConfig(scenario, policy, episodes=1, seed=11),
                                    root / f"{scenario}-{policy}", OPTS)
            out[scenario, policy] = run
    return out


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_sumo_drivers_succeed_without_crashes(rollouts, scenario):
    eps = rollouts[scenario, "sumo"].read_table("episodes.csv")
    assert len(eps) >= 20
    assert (eps["outcome"] == "success").mean() >= 0.9
    assert (eps["outcome"] == "crash").sum() == 0


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_random_fails_more_often_than_sumo(rollouts, scenario):
    rnd = run_metrics(rollouts[scenario, "random"].read_table("episodes.csv"), OPTS["horizon"])
    ref = run_metrics(rollouts[scenario, "sumo"].read_table("episodes.csv"), OPTS["horizon"])
    assert 1 - rnd["success_rate"] > 1 - ref["success_rate"]
    assert rnd["safety"] > ref["safety"]


def test_run_directory_contract(rollouts):
    run = RunDir.open(rollouts["t-intersection", "sumo"].path)
    assert run.status == "complete" and run.meta["world"] == "drive"
    assert run.config["scenario"] == "t-intersection" and run.config["policy"] == "sumo"
    assert run.config["horizon"] == 200 and run.meta["seed"] == 11
    eps = run.read_table("episodes.csv")
    for col in ("episode", "agent", "spawn_step", "end_step", "outcome", "return", "distance_m",
                "mean_speed_kmh", "irrational", "mean_emotion", "max_emotion"):
        assert col in eps.columns
    assert eps["agent"].is_unique
    assert set(eps["outcome"]) <= {"success", "crash", "off_route", "timeout"}
    traj = run.read_table("trajectories.csv")
    assert set(traj["agent"]) <= set(eps["agent"]) and len(traj) > len(eps)


def test_same_seed_same_records(tmp_path):
    cfg = RolloutConfig("bottleneck", "random", episodes=1, seed=5)
    opts = {"horizon": 60, "num_agents": 6, "emotion": "both", "end_factor": 2}
    a = run_drive_rollout(cfg, tmp_path / "a", opts).read_table("episodes.csv")
    b = run_drive_rollout(cfg, tmp_path / "b", opts).read_table("episodes.csv")
    pd.testing.assert_frame_equal(a, b)


def test_video_gifs_of_the_first_episodes_and_the_same_records(tmp_path):
    from PIL import Image

    opts = {"horizon": 30, "num_agents": 6, "end_factor": 2}
    plain = run_drive_rollout(RolloutConfig("t-intersection", "random", episodes=2, seed=3),
                              tmp_path / "plain", opts)
    filmed = run_drive_rollout(RolloutConfig("t-intersection", "random", episodes=2, seed=3,
                                             video=1), tmp_path / "filmed", opts)
    gifs = sorted((filmed.path / "videos").iterdir())
    assert [g.name for g in gifs] == ["episode_0000.gif"]
    with Image.open(gifs[0]) as gif:
        assert gif.n_frames > 5  # a frame every 5 of the 30-60 decisions, and the end
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames // 2)
        assert (np.asarray(gif.convert("RGB")) != first).any()  # the vehicles moved
    for name in ("episodes.csv", "trajectories.csv"):
        pd.testing.assert_frame_equal(plain.read_table(name), filmed.read_table(name))


def test_cli_rollout_report_and_plot(oih, tmp_path):
    out = tmp_path / "run"
    res = oih("drive", "rollout", "--scenario", "bottleneck", "--agents", "6", "--horizon",
              "80", "--seed", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "success" in res.stdout and (out / "episodes.csv").is_file()
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete"
    # the life cap in force is recorded: the cut at 5 x 80 leaves a late spawn 320 decisions
    assert meta["config"]["end_factor"] == 5 and meta["config"]["life_cap"] == 320
    assert "warning" not in res.stderr  # 32 s: longer than the shortest trips (14 s)
    assert not (out / "videos").exists()
    capped = tmp_path / "capped"
    res = oih("drive", "rollout", "--scenario", "bottleneck", "--agents", "4", "--horizon",
              "20", "--end-factor", "3", "--life-cap", "30", "--out", str(capped))
    assert res.returncode == 0, res.stderr
    cfg = json.loads((capped / "run.json").read_text())["config"]
    assert (cfg["end_factor"], cfg["life_cap"]) == (3, 30)
    # 30 decisions are 3 s: the run goes ahead, with one warning line that says why
    warn = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "at most 30 decisions (3 s)" in warn[0]
    ends = pd.read_csv(capped / "episodes.csv")
    assert (ends.end_step - ends.spawn_step).max() <= 30
    filmed = tmp_path / "filmed"
    res = oih("drive", "rollout", "--scenario", "bottleneck", "--agents", "4", "--horizon",
              "20", "--episodes", "3", "--video", "--video-episodes", "2", "--out", str(filmed))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (filmed / "videos").iterdir()) == [
        "episode_0000.gif", "episode_0001.gif"]
    rep = oih("report", "drive", str(out))
    assert rep.returncode == 0 and "bottleneck" in rep.stdout and "Success Rate" in rep.stdout
    png = tmp_path / "traj.png"
    res = oih("drive", "plot", str(out), "--out", str(png))
    assert res.returncode == 0, res.stderr
    import matplotlib.image as plt_image

    img = plt_image.imread(png)[..., :3]  # the bottleneck's roads, in their grey
    assert np.all(np.abs(img - 0x8C / 255) < 0.02, axis=-1).mean() > 0.01
    q = (img * 255).round().astype(np.int64)
    assert len(np.unique(q[..., 0] * 65536 + q[..., 1] * 256 + q[..., 2])) > 10
    # a complete run is never overwritten without --force, and stays intact
    before = (out / "episodes.csv").read_bytes()
    res = oih("drive", "rollout", "--agents", "6", "--horizon", "80", "--out", str(out))
    assert res.returncode != 0 and "--force" in res.stderr
    assert (out / "episodes.csv").read_bytes() == before


@pytest.mark.parametrize("args, needle", [
    (["--scenario", "highway"], f"valid choices: {', '.join(SCENARIOS)}"),
    (["--policy", "greedy"], "valid choices: random, sumo"),
    (["--emotion", "angry"], "valid choices: off, obs, act, both"),
    (["--emotion-model", "calm"], "valid choices: stall, peak-drop"),
    (["--episodes", "0"], "--episodes must be a positive"),
    (["--video-episodes", "0"], "--video-episodes must be a positive"),
    (["--agents", "-4"], "--agents must be a positive"),
    (["--horizon", "0"], "--horizon must be a positive"),
    (["--end-factor", "0"], "--end-factor must be a positive"),
    (["--life-cap", "0"], "--life-cap must be a positive"),
    (["--horizon", "80", "--life-cap", "500"], "life_cap 500 exceeds the 320"),
    (["--seed", "-1"], "--seed must be zero or positive"),
    (["--episodes", "abc"], "Invalid value for '--episodes'"),
    (["--warp", "9"], "No such option: --warp"),
])
def test_cli_bad_input_one_line(oih, tmp_path, args, needle):
    res = oih("drive", "rollout", *args, "--out", str(tmp_path / "x"))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in res.stderr
    assert not (tmp_path / "x").exists()


def test_cli_unwritable_output_and_not_a_run_dir(oih, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = oih("drive", "rollout", "--agents", "2", "--horizon", "5", "--out",
              str(blocker / "run"))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    res = oih("drive", "plot", str(tmp_path))
    assert res.returncode == 2 and "not a run directory" in res.stderr
    res = oih("report", "drive", str(tmp_path / "missing"))
    assert res.returncode == 2 and "not a run directory" in res.stderr


def test_irrational_drivers_waiting_at_the_neck_get_angry():
    """Natural traffic: with every spawn slot taken (40 agents) SUMO's drivers queue at the
    neck; the emotion of the irrational agents rises while they wait there, and their
    observation noise follows it."""
    from sumo_nets import make_env

    env = make_env("bottleneck", driver="sumo", emotion="obs", irrational_fraction=1.0,
                   horizon=300, num_agents=40)
    angry, series = [], {}
    try:
        env.reset(seed=4)
        while env.agents:
            _, _, _, _, info = env.step({})
            for a, i in info.items():
                series.setdefault(a, []).append(i["emotion"])
                if i["emotion"] > 0.5:
                    angry.append((a, i["x"], i["y"], i["emotion"], i["noise"]["obs_std"]))
    finally:
        env.close()
    assert angry, "nobody waited long enough to get angry"
    for _a, x, y, e, std in angry:
        # eastbound (y < 0) queue before the merge taper (x 90..126), westbound before the
        # split taper (x 146..182)
        assert (y < 0 and 60 < x < 126) or (y > 0 and 146 < x < 215), (x, y)
        assert std == pytest.approx(0.2 * e)
    for a in {row[0] for row in angry}:
        s = np.array(series[a])
        start = int(np.argmax(s > 0))
        peak = int(np.argmax(s))
        # rises while waiting (stop-and-go in the queue makes small dips)
        rising = np.diff(s[start:peak + 1])
        assert s[peak] > 0.5 and (rising >= 0).mean() >= 0.8


def test_a_foreign_folder_is_never_used_as_a_run_directory(tmp_path):
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "episodes.csv").write_text("precious\n")
    with pytest.raises(ValueError, match="not a run directory"):
        run_drive_rollout(RolloutConfig("bottleneck", "sumo"), mine, {"horizon": 5})
    assert (mine / "episodes.csv").read_text() == "precious\n"
