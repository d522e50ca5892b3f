"""Learning: a world-free core here, one subpackage per world.

- ``algos.nav``: the A3C family for object-goal navigation (its docstring tells one update).
- ``algos.drive``: the PPO family for multi-agent driving (likewise).
- The core, which knows no env: ``ppo`` (config, clipped losses, the update),
  ``gae`` (GAE over a flat multi-agent batch), ``policy`` (the squashed-Gaussian
  actor-critic), ``copo`` (LCF distribution, coordinated advantage, meta-gradient),
  ``mine`` (the MINE estimator), ``nepo`` (cross-empowerment on MINE),
  ``checkpoint`` (atomic checkpoints, RNG states), ``roofline`` (the benches' product
  rates), ``tanh`` (numpy's tanh with torch's derivatives, for the MLPs and LSTMs).

The core's public names are re-exported here, lazily: ``import algos.x`` for a module
that needs no torch (e.g. a rollout with a scripted policy) must not pay for importing
torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    **dict.fromkeys(
        [
            "LCFDistribution",
            "coordinated_advantage",
            "global_surrogate_grad",
            "grad_dots_per_sample",
            "lcf_grad_dots",
            "lcf_meta_loss",
            "lcf_meta_update",
            "policy_log_prob_fn",
        ],
        "algos.copo",
    ),
    **dict.fromkeys(["compute_gae", "contiguous_order"], "algos.gae"),
    **dict.fromkeys(
        ["MINE", "estimate_mi", "shuffled", "train_mine"], "algos.mine"
    ),
    **dict.fromkeys(
        ["ActorCritic", "ActOutput", "SquashedGaussian", "tanh_log_det_jacobian"],
        "algos.policy",
    ),
    **dict.fromkeys(
        [
            "PPOBatch",
            "PPOConfig",
            "PPOLoss",
            "clipped_surrogate_loss",
            "clipped_value_loss",
            "entropy_loss",
            "minibatch_indices",
            "normalize",
            "ppo_loss",
            "ppo_update",
        ],
        "algos.ppo",
    ),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'algos' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
