# NePO with the ablation's estimator (MINE's marginal actions shuffled across the minibatch,
# which measures I(a; o, SA_j) = I(a; o) + I(a; SA_j | o) instead of eq. 6.4's conditional
# I(a; SA_j | o)) against IPPO at an equal budget, on the T-intersection: does the
# estimator, not the cross-empowerment, move NePO away from IPPO? 1M agent-steps per run
# (success plateaus by 0.6M under these settings), otherwise the drive-results settings;
# every run evaluated on the same 10 episodes, emotion off. `mi-marginal` is read by NePO
# only (IPPO ignores it). One grid block per seed, so a stopped sweep has whole seeds done.
description: NePO with shuffled MINE marginals against IPPO, T-intersection, 1M agent-steps
world: drive
thesis: table-6-1
grid:
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [0]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [1]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [2]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [3]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [4]}
budget: 1000000
emotion: ["off"]
train: {workers: 1, overlap: true, respawn-slots: entry, batch: 16384, mi-marginal: shuffled}
eval: {episodes: 10, workers: 1}
scales:
  mini:
    grid: {seed: [0]}
    budget: 20000
    train: {horizon: 100, end-factor: 11, batch: 1024}
    eval: {episodes: 2}
  full: {}
