"""Generalised advantage estimation over many agents' trajectories of different lengths.

Layout: one flat array per quantity, in which every agent's trajectory segment is
contiguous and in time order (agent 0's steps, then agent 1's, ...). Each segment ends
with a step flagged ``terminated`` (the episode really ended: crash, success, off-route)
or ``truncated`` (the segment was cut: horizon, time limit, or the end of a rollout
fragment). The two flags differ only in the bootstrap:

- terminated: the value after the step is 0 (there is no future);
- truncated: the value after the step is V(final observation), passed in
  ``next_values`` — treating it as termination would teach the critic that the horizon
  is a cliff (CleanRL's PPO makes that mistake).

Either flag stops the backward recursion, so advantages never leak across segments.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _as_1d(name: str, x: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} has length {a.shape[0]}, expected {n}")
    return a


def contiguous_order(agent_keys: ArrayLike) -> NDArray[np.intp]:
    """Permutation from a time-major multi-agent buffer (rows appended env step by env
    step, agents interleaved) to the contiguous layout above: a *stable* sort by agent
    key, so each agent's rows keep their time order. A key must name one trajectory
    (the env never reuses agent ids; if ids were reused, pair them with an episode
    index)."""
    return np.argsort(np.asarray(agent_keys), kind="stable")


def compute_gae(
    rewards: ArrayLike,
    values: ArrayLike,
    next_values: ArrayLike,
    terminated: ArrayLike,
    truncated: ArrayLike,
    gamma: float = 0.99,
    lam: float = 0.95,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """GAE(λ) advantages and λ-returns (advantage + value, the critic's target).

    All inputs are flat arrays of length N (see the module docstring for the layout):
    ``values[t] = V(o_t)``, ``next_values[t] = V(o_{t+1})`` (see ``next_values_from``),
    ``terminated``/``truncated`` boolean. The last step must end a segment, so a caller
    that forgets to flag a rollout cut gets an error instead of silent leakage.
    """
    r = _as_1d("rewards", rewards)
    n = r.shape[0]
    v = _as_1d("values", values, n)
    nv = _as_1d("next_values", next_values, n)
    term = np.asarray(terminated, dtype=bool)
    trunc = np.asarray(truncated, dtype=bool)
    if term.shape != (n,) or trunc.shape != (n,):
        raise ValueError("terminated and truncated must have the same length as rewards")
    if np.any(term & trunc):
        # Gymnasium allows both; the episode did end, so termination wins (no bootstrap).
        trunc = trunc & ~term
    end = term | trunc
    if n and not end[-1]:
        raise ValueError("the last step must be terminated or truncated (end of a segment)")

    not_term = 1.0 - term.astype(np.float64)
    deltas = r + gamma * not_term * nv - v
    carry_mask = gamma * lam * (1.0 - end.astype(np.float64))
    adv = np.empty(n, dtype=np.float64)
    # The recursion is sequential; a plain loop over Python floats is faster than numpy
    # scalar indexing and is a few ms for the ~10^4 steps of one update.
    d_list = deltas.tolist()
    c_list = carry_mask.tolist()
    running = 0.0
    out = [0.0] * n
    for t in range(n - 1, -1, -1):
        running = d_list[t] + c_list[t] * running
        out[t] = running
    adv[:] = out
    return adv, adv + v
