"""reports.emotion: the waiting definition and the emotion picture of a drive run."""

import numpy as np
import pytest

from reports.emotion import GROUPS, longest_wait, plot_emotion, waiting
from reports.records import RunDir, RunDirError


def test_waiting_is_the_mean_speed_over_a_second():
    dt = 0.1
    crawl = np.tile([0.3, 0.3, 0.7], 40)  # 0.43 m/s on average, blips above 0.5 m/s
    assert longest_wait(crawl, dt) == pytest.approx(len(crawl) * dt)
    moving = np.full(100, 0.8)
    assert not waiting(moving, dt).any() and longest_wait(moving, dt) == 0.0
    # 3 s stopped between drives: a 3 s wait, give or take the one-second mean
    v = np.concatenate([np.full(50, 5.0), np.zeros(30), np.full(50, 5.0)])
    assert 2.0 <= longest_wait(v, dt) <= 3.0


def test_plot_emotion_png_and_missing_columns(tmp_path):
    cfg = dict(scenario="bottleneck", policy="sumo", emotion="obs", emotion_model="stall",
               decision_repeat=5, step_length=0.02, trajectory_every=5)
    run = RunDir.create(tmp_path / "run", world="drive", command="drive rollout", config=cfg,
                        seed=0)
    rows = []
    for k in range(40):  # a waiting and a moving irrational agent, 0.5 s samples
        rows.append(dict(episode=0, agent="w", step=5 * k, x=0.0, y=0.0, speed=0.0,
                         emotion=min(1.0, k / 10), irrational=1))
        rows.append(dict(episode=0, agent="m", step=5 * k, x=float(k), y=0.0, speed=8.0,
                         emotion=0.0, irrational=1))
    for k in range(40):  # a non-irrational agent that waits: not in the picture
        rows.append(dict(episode=0, agent="r", step=5 * k, x=0.0, y=0.0, speed=0.0,
                         emotion=0.0, irrational=0))
    for k in range(10):  # waits 5 s between drives, emotion 0.6 at its stop: "between"
        rows.append(dict(episode=0, agent="b", step=5 * k, x=0.0, y=0.0,
                         speed=0.0 if k >= 3 else 6.0, emotion=0.6 if k == 8 else 0.1,
                         irrational=1))
    run.append_rows("trajectories.csv", rows)
    out = tmp_path / "e.png"
    summary = plot_emotion(run.path, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary.dt == pytest.approx(0.5)
    # w waits its whole 20 s life and reaches e = 1; m never stops; b stops for 3.5 s, and
    # waits 3 s by the one-second mean (its first stopped sample still averages 3 m/s)
    assert [len(summary.series[g]) for g in GROUPS] == [1, 1, 1]
    assert summary.angry_share(GROUPS[0]) == 1.0 and summary.angry_share(GROUPS[2]) == 0.0
    assert summary.angry_share(GROUPS[1]) == 1.0
    # waiting samples: w's 40 and b's 4..9; moving: m's 40 and b's 0..3
    assert summary.waiting_e.size == 46 and summary.moving_e.size == 44
    assert summary.moving_e.max() == pytest.approx(0.1)
    assert summary.lines()[0] == "waited ≥ 10 s: 1 agents, 100 % reach e > 0.5"
    bare = RunDir.create(tmp_path / "bare", world="drive", command="drive rollout",
                         config=cfg, seed=0)
    bare.append_rows("trajectories.csv", [dict(episode=0, agent="a", step=0, x=0.0, y=0.0)])
    with pytest.raises(RunDirError, match="lacks column"):
        plot_emotion(bare.path, tmp_path / "f.png")


def test_oih_drive_emotion_prints_the_groups_and_refuses_calm_runs(oih_inprocess, tmp_path):
    cfg = dict(scenario="t-intersection", method="nepo", emotion="act", decision_repeat=5,
               step_length=0.02, trajectory_every=5)
    run = RunDir.create(tmp_path / "eval", world="drive", command="drive eval", config=cfg,
                        seed=0)
    run.append_rows("trajectories.csv", [
        dict(episode=0, agent="w", step=5 * k, x=0.0, y=0.0, speed=0.0, emotion=1.0,
             irrational=1) for k in range(30)])
    code, out, err = oih_inprocess("drive", "emotion", run.path, "--out", tmp_path / "e.png")
    assert code == 0, err
    assert out.splitlines()[0] == "waited ≥ 10 s: 1 agents, 100 % reach e > 0.5"
    assert (tmp_path / "e.png").exists()
    calm = RunDir.create(tmp_path / "calm", world="drive", command="drive eval", config=cfg,
                         seed=0)
    calm.append_rows("trajectories.csv", [dict(episode=0, agent="a", step=0, x=0.0, y=0.0,
                                               speed=1.0, emotion=0.0, irrational=0)])
    code, out, err = oih_inprocess("drive", "emotion", calm.path, "--out", tmp_path / "f.png")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "has no irrational agents" in err and not (tmp_path / "f.png").exists()
