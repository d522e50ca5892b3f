"""Learning algorithms: the A3C family (navigation) and the PPO family (driving).

The env-independent PPO-family core is re-exported here, lazily: ``import algos.x`` for
a module that needs no torch (e.g. a rollout with a scripted policy) must not pay for
importing torch.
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
        ["MINE", "estimate_mi", "mi_lower_bound", "shuffled", "train_mine"], "algos.mine"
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
