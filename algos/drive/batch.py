"""From rollout fragments to one PPO batch: contiguous per-agent segments, GAE per critic,
and the advantage each method's surrogate uses.

Critic heads and their rewards/discounts:

- ``ego``: the agent's own reward, γ;
- ``neighbour`` (CoPO): the mean reward of the agent's neighbours within 40 m, γ;
- ``global`` (CoPO): the mean reward over all agents of the env step, γ = 1 (CoPO).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from algos.copo import coordinated_advantage
from algos.drive.workers import Fragment
from algos.gae import compute_gae, contiguous_order
from algos.ppo import PPOBatch

REWARD_COLUMN = {"ego": 0, "neighbour": 1, "global": 2}
WORKER_KEY_STRIDE = 10**13
"""Keys of worker w are offset by w x this, above any worker's own keys (episode x
`algos.drive.workers.EPISODE_KEY_STRIDE` + agent), so segments never merge across workers."""


@dataclass
class TrainBatch:
    """A PPO batch plus what CoPO's meta-update and the logs need."""

    ppo: PPOBatch
    """What ``ppo_update`` reads: rows in segment order, the method's advantage. Its
    ``obs`` are the rows the actor saw, so for CoPO they end with (φ+1)/2 as collected."""
    adv: dict[str, torch.Tensor]
    """Un-normalised GAE advantages per critic head."""
    phi: torch.Tensor
    """LCF φ of each row's agent."""
    eps: torch.Tensor
    """Rollout noise of each row's action (raw = mean + std·eps)."""
    keys: torch.Tensor
    """The agent (trajectory) key of each row, unique across workers."""


def merge(frags: Sequence[Fragment]) -> dict[str, np.ndarray]:
    """Concatenate fragments (keys made unique across workers) and reorder rows so every
    trajectory segment is contiguous and in time order."""
    keys = np.concatenate([f.keys + np.int64(w) * WORKER_KEY_STRIDE
                           for w, f in enumerate(frags)])
    order = contiguous_order(keys)
    out: dict[str, np.ndarray] = {"keys": keys[order]}
    for name in ("obs", "raw", "eps", "log_prob", "values", "next_values", "rewards", "phi",
                 "terminated", "truncated"):
        out[name] = np.concatenate([getattr(f, name) for f in frags])[order]
    if frags[0].central is not None:
        out["central"] = np.concatenate([f.central for f in frags])[order]
    return out


def build_batch(frags: Sequence[Fragment], heads: Sequence[str], method: str, gamma: float,
                lam: float) -> TrainBatch:
    """GAE per critic head and the method's advantage (CoPO: the coordinated advantage
    cos(φπ/2)·A_ego + sin(φπ/2)·A_nei; others: A_ego)."""
    d = merge(frags)
    adv_cols, ret_cols = [], []
    for h, name in enumerate(heads):
        g = 1.0 if name == "global" else gamma
        adv, ret = compute_gae(d["rewards"][:, REWARD_COLUMN[name]], d["values"][:, h],
                               d["next_values"][:, h], d["terminated"], d["truncated"], g, lam)
        adv_cols.append(adv)
        ret_cols.append(ret)
    f32 = torch.float32
    adv = {name: torch.as_tensor(a, dtype=f32) for name, a in zip(heads, adv_cols, strict=True)}
    phi = torch.as_tensor(d["phi"], dtype=f32)
    if method == "copo":
        surrogate_adv = coordinated_advantage(adv["ego"], adv["neighbour"], phi)
    else:
        surrogate_adv = adv["ego"]
    central = d.get("central")
    ppo = PPOBatch(
        obs=torch.as_tensor(d["obs"], dtype=f32),
        raw=torch.as_tensor(d["raw"], dtype=f32),
        log_prob=torch.as_tensor(d["log_prob"], dtype=f32),
        advantages=surrogate_adv,
        values=torch.as_tensor(d["values"], dtype=f32),
        returns=torch.as_tensor(np.stack(ret_cols, axis=1), dtype=f32),
        central=None if central is None else torch.as_tensor(central, dtype=f32),
    )
    return TrainBatch(ppo, adv, phi, torch.as_tensor(d["eps"], dtype=f32),
                      torch.as_tensor(d["keys"]))
