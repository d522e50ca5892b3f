"""Learning regression: IPPO on the bottleneck (6 agents, horizon 100, episodes cut at
400 decisions, so the per-agent life cap is 300 decisions = 30 s, time enough for the
bottleneck's 14-20 s trips and short enough that the initial policy's first episode ends
within the first update) raises the mean env-episode return well above its initial
policy's.

Measured with exactly these settings (one rollout process, 15 updates of 2048
agent-steps, about 20 s here): the episode finished by the initial policy's rollout
(update 1) returned 46 / 81 / 67 for seeds 0 / 1 / 2, and the mean episode return over
updates 11-15 was 1449 / 1232 / 1281: gains of 1402 / 1151 / 1214. The test asks seed 0
for a gain of at least 600 (about half the smallest measured gain, 1151).
"""

import numpy as np
import pandas as pd
import pytest

from algos.drive.train import TrainConfig, train

MIN_GAIN = 600.0


@pytest.mark.slow
def test_ippo_learns_on_the_bottleneck(tmp_path, one_thread):
    cfg = TrainConfig(scenario="bottleneck", method="ippo", seed=0, steps=15 * 2048,
                      workers=1, batch_size=2048, num_agents=6, horizon=100, end_factor=4,
                      checkpoint_every=100)
    train(cfg, tmp_path / "run")
    prog = pd.read_csv(tmp_path / "run" / "progress.csv")
    assert len(prog) == 15
    initial = prog["episode_return"].iloc[0]
    final = np.nanmean(prog["episode_return"].iloc[-5:])
    assert np.isfinite(initial), "the initial policy's rollout should finish an episode"
    assert final - initial >= MIN_GAIN, (initial, final)
