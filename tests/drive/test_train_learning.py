"""Learning regression: IPPO on the bottleneck (6 agents, horizon 100, episodes cut at
200 decisions) raises the mean env-episode return well above its initial policy's.

Measured with exactly these settings (one rollout process, 15 updates of 2048
agent-steps, about 16 s here): the episode finished by the initial policy's rollout
(update 1) returned 22 / 48 / 49 for seeds 0 / 1 / 2, and the mean episode return over
updates 11–15 was 1403 / 908 / 1013: gains of 1380 / 860 / 964. The test asks seed 0
for a gain of at least 600 (below the smallest measured gain, 860).
"""

import numpy as np
import pandas as pd
import pytest

from algos.drive.train import TrainConfig, train

MIN_GAIN = 600.0


@pytest.mark.slow
def test_ippo_learns_on_the_bottleneck(tmp_path, one_thread):
    cfg = TrainConfig(scenario="bottleneck", method="ippo", seed=0, steps=15 * 2048,
                      workers=1, batch_size=2048, num_agents=6, horizon=100, end_factor=2,
                      checkpoint_every=100)
    train(cfg, tmp_path / "run")
    prog = pd.read_csv(tmp_path / "run" / "progress.csv")
    assert len(prog) == 15
    initial = prog["episode_return"].iloc[0]
    final = np.nanmean(prog["episode_return"].iloc[-5:])
    assert np.isfinite(initial), "the initial policy's rollout should finish an episode"
    assert final - initial >= MIN_GAIN, (initial, final)
