"""reports.emotion: the waiting definition and the emotion picture of a drive run."""

import numpy as np
import pytest

from reports.emotion import longest_wait, plot_emotion, waiting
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
    run.append_rows("trajectories.csv", rows)
    out = plot_emotion(run.path, tmp_path / "e.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    bare = RunDir.create(tmp_path / "bare", world="drive", command="drive rollout",
                         config=cfg, seed=0)
    bare.append_rows("trajectories.csv", [dict(episode=0, agent="a", step=0, x=0.0, y=0.0)])
    with pytest.raises(RunDirError, match="lacks column"):
        plot_emotion(bare.path, tmp_path / "f.png")
