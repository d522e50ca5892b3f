"""Learning algorithms: the A3C family (navigation) and the PPO family (driving).

The env-independent PPO-family core is re-exported here; submodules hold the details.
"""

from algos.copo import (
    LCFDistribution,
    coordinated_advantage,
    global_reward,
    global_surrogate_grad,
    grad_dots_per_sample,
    lcf_grad_dots,
    lcf_meta_loss,
    lcf_meta_update,
    neighbour_mask,
    neighbourhood_reward,
    policy_log_prob_fn,
)
from algos.gae import compute_gae, next_values_from
from algos.mine import MINE, estimate_mi, mi_lower_bound, shuffled, train_mine
from algos.policy import ActorCritic, ActOutput, SquashedGaussian, tanh_log_det_jacobian
from algos.ppo import (
    PPOConfig,
    PPOLoss,
    clipped_surrogate_loss,
    clipped_value_loss,
    entropy_loss,
    minibatch_indices,
    normalize,
    ppo_loss,
)

__all__ = [
    "MINE",
    "ActOutput",
    "ActorCritic",
    "LCFDistribution",
    "PPOConfig",
    "PPOLoss",
    "SquashedGaussian",
    "clipped_surrogate_loss",
    "clipped_value_loss",
    "compute_gae",
    "coordinated_advantage",
    "entropy_loss",
    "estimate_mi",
    "global_reward",
    "global_surrogate_grad",
    "grad_dots_per_sample",
    "lcf_grad_dots",
    "lcf_meta_loss",
    "lcf_meta_update",
    "mi_lower_bound",
    "minibatch_indices",
    "neighbour_mask",
    "neighbourhood_reward",
    "next_values_from",
    "normalize",
    "policy_log_prob_fn",
    "ppo_loss",
    "shuffled",
    "tanh_log_det_jacobian",
    "train_mine",
]
