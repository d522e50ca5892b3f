"""SAVN parts (Wortsman et al. 2019) for the thesis's adaptation rule (eq 4.1).

The inner step adapts θ_total = {θ, θ_π} with a learned loss L_Adapt(·; φ):
θ' = θ − α ∇_θ L_Adapt (first line of eq 4.1). The outer step back-propagates the policy
loss at θ' into θ (second order, through ∇_θ L_Adapt) and into φ (third line). Use with
``torch.func.functional_call(model, params, args)`` so the model runs on θ'.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
import torch.nn.functional as F
from torch import Tensor, nn


class LearnedLoss(nn.Module):
    """L_Adapt(φ): ‖TCN([h_t ⊕ π(x_t)]_t)‖₂, a causal temporal conv net as in SAVN.

    Channels (10, 1), kernel 2, dilation 2^i (as SAVN's TemporalConvNet), left padding so
    every output step sees only its past and any T >= 1 works; ReLU between the layers.
    """

    def __init__(self, hidden: int = 512, n_actions: int = 6,
                 channels: tuple[int, ...] = (10, 1), kernel: int = 2):
        super().__init__()
        self.kernel = kernel
        sizes = [hidden + n_actions, *channels]
        self.convs = nn.ModuleList(
            nn.Conv1d(a, b, kernel, dilation=2 ** i)
            for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True))
        )

    def forward(self, hidden_seq: Tensor, probs_seq: Tensor) -> Tensor:
        """hidden_seq (T, hidden), probs_seq (T, n_actions) -> non-negative scalar."""
        x = torch.cat([hidden_seq, probs_seq], dim=-1).T.unsqueeze(0)  # (1, channels, T)
        for i, conv in enumerate(self.convs):
            x = conv(F.pad(x, ((self.kernel - 1) * conv.dilation[0], 0)))
            if i < len(self.convs) - 1:
                x = F.relu(x)
        return torch.linalg.vector_norm(x)


def inner_step(loss: Tensor, params: dict[str, Tensor], adapted: Iterable[str], lr: float,
               create_graph: bool) -> dict[str, Tensor]:
    """One SGD step θ' = θ − lr ∇_θ loss on the ``adapted`` names (eq 4.1, first line).

    Other entries are passed through as the same tensor objects. With create_graph=True the
    gradient itself is differentiable, so θ' is a function of θ through ∇_θ loss (the
    second-order MAML term) and of the learned loss's parameters φ; with False only the
    identity path θ' ← θ remains (first-order MAML) and φ gets no meta-gradient.
    Parameters the loss does not use get a zero gradient (they stay as they are).
    """
    names = list(adapted)
    missing = [n for n in names if n not in params]
    if missing:
        raise KeyError(f"adapted names not in params: {missing[:3]}")
    grads = torch.autograd.grad(loss, [params[n] for n in names], create_graph=create_graph,
                                allow_unused=True)
    out = dict(params)
    for name, grad in zip(names, grads, strict=True):
        if grad is not None:
            out[name] = params[name] - lr * grad
    return out


def adapted_names(model: nn.Module, exclude_prefixes: tuple[str, ...]) -> list[str]:
    """Trainable parameter names the inner loop adapts: all but those starting with a prefix.

    Plain string prefixes, as SAVN's ``ll_`` / ``critic`` (include the dot, e.g.
    ``"critic."``, to match one submodule exactly).
    """
    return [name for name, p in model.named_parameters()
            if p.requires_grad and not name.startswith(tuple(exclude_prefixes))]
