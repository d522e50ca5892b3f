"""Self-awareness, emotion and the noise of irrational drivers (thesis 2.2.2.1, 6.2.1, 6.3.4).

- SA (eq. 6.3, speed term only, normalised): SA(t) = g * SA(t-1) + (1 - g) * r_speed(t), with
  r_speed = speed / max_speed * on_route in [0, 1], so SA stays in [0, 1].
- Emotion: while SA is improving (higher than `window` decisions ago) e = 0 and the
  reference level follows SA; otherwise e = min(1, exp(kappa * (reference - SA)) - 1), a
  truncated exponential of the drop in SA that keeps rising while the agent makes no
  progress (e.g. waiting at the neck) and is capped at 1.
- Irrational agents (a seeded subset) get noise scaled by e: `obs` drops lidar returns and
  neighbours with probability p * e and adds Gaussian noise of std s * e; `act` adds
  Gaussian action noise of std s * e; `both` does both. Every draw uses the env's RNG.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Mood:
    """Per-agent SA and emotion state."""

    window: int
    """Decisions over which SA must rise to count as improving."""
    sa: float = 0.0
    """Self-awareness in [0, 1]."""
    reference: float = 0.0
    """SA level the drop is measured from (follows SA while it improves)."""
    emotion: float = 0.0
    """Emotion in [0, 1]."""
    history: deque = field(default_factory=deque)
    """The last window + 1 SA values."""

    def update(self, r_speed: float, gamma: float, gain: float) -> None:
        self.sa = gamma * self.sa + (1.0 - gamma) * float(r_speed)
        self.history.append(self.sa)
        if len(self.history) > self.window + 1:
            self.history.popleft()
        past = self.history[0] if len(self.history) > self.window else 0.0
        if self.sa > past:
            self.reference = self.sa
            self.emotion = 0.0
        else:
            drop = max(self.reference - self.sa, 0.0)
            self.emotion = float(min(1.0, np.expm1(gain * drop)))


def noisy_observation(obs: np.ndarray, emotion: float, rng: np.random.Generator, *,
                      lidar: slice, neighbours: slice, neighbour_width: int, std: float,
                      drop_prob: float, neighbour_sa: slice | None = None
                      ) -> tuple[np.ndarray, dict]:
    """Emotion-scaled observation noise; returns the noisy copy and what was applied."""
    out = obs.copy()
    p = drop_prob * emotion
    beams = out[lidar]
    drop_b = rng.random(beams.shape[0]) < p
    beams[drop_b] = 1.0  # a missed return reads as free space
    nb = out[neighbours].reshape(-1, neighbour_width)
    drop_n = (rng.random(nb.shape[0]) < p) & (nb[:, -1] > 0)
    nb[drop_n] = 0.0
    out[neighbours] = nb.reshape(-1)
    if neighbour_sa is not None:  # a missed neighbour's shared SA is missed too
        sa = out[neighbour_sa]
        sa[drop_n] = 0.0
        out[neighbour_sa] = sa
    sigma = std * emotion
    out += rng.normal(0.0, sigma, out.shape) if sigma > 0 else 0.0
    np.clip(out, -1.0, 1.0, out=out)
    return out, {"obs_std": sigma, "dropped_beams": int(drop_b.sum()),
                 "dropped_neighbours": int(drop_n.sum())}


def noisy_action(action: np.ndarray, emotion: float, rng: np.random.Generator,
                 std: float) -> tuple[np.ndarray, dict]:
    sigma = std * emotion
    noise = rng.normal(0.0, sigma, action.shape) if sigma > 0 else np.zeros_like(action)
    return np.clip(action + noise, -1.0, 1.0), {"act_std": sigma,
                                               "act_noise": noise.round(6).tolist()}
