"""Self-awareness, emotion and the noise of irrational drivers (thesis 2.2.2.1, 6.2.1, 6.3.4).

- SA (eq. 6.3, speed term only, normalised): SA(t) = g * SA(t-1) + (1 - g) * r_speed(t), with
  r_speed = speed / max_speed * on_route in [0, 1], so SA stays in [0, 1].
- Emotion (thesis 2.2.2.1: a truncated exponential of the temporal difference in SA; anger
  grows as the improvement of SA drops), three models (`DriveConfig.emotion_model`):

  - ``stall`` (default): a stall clock W (seconds). SA counts as *improving* when it rose by
    more than ``min_gain`` over the last ``window`` decisions (pro rata over the decisions
    of a younger agent, from SA 0). W grows by one decision's
    time while SA is not improving and lies below ``sa_threshold`` (the agent makes no
    progress: it waits, crawls or has just stopped), drains by ``drain_rate`` times a
    decision's time while SA improves, and holds otherwise (steady driving at a good
    speed); it is capped at T, so a long wait is forgiven after T / drain_rate seconds of
    progress. e = min(1, 2^(W / T) - 1) with T = ``stall_time``: 0 without a stall, 0.5
    after 0.585 T, 1 after T seconds without progress. An agent that queues from its
    spawn has SA near 0 and no improvement, so its clock runs from its first decision.
  - ``sa-level`` (for ablations): e = min(1, 2^(1 - SA / ``sa_calm``) - 1) below
    ``sa_calm``, 0 above it: the noise as an inverse function of SA's level (thesis 6.3.4,
    "the magnitude of the noise is increased exponentially"), with no reference to SA's
    change. It fires on every agent that is slow on average, including one whose SA is
    still warming up after its spawn (SA starts at 0, so e = 1 at the spawn).
  - ``peak-drop`` (the earlier model, kept for ablations): while SA is improving (higher
    than ``window`` decisions ago) e = 0 and the reference level follows SA; otherwise
    e = min(1, exp(gain * (reference - SA)) - 1), a truncated exponential of the drop in
    SA from the held peak. It never fires for an agent that has no peak (queued from its
    spawn).
- Irrational agents (a seeded subset) get noise scaled by e: `obs` drops lidar returns and
  neighbours with probability p * e and adds Gaussian noise of std s * e; `act` adds
  Gaussian action noise of std s * e; `both` does both. Every draw uses the env's RNG.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sumo_nets.config import DriveConfig

# The defaults of a bare Mood are the config's, written once there.
_DEFAULTS = DriveConfig()


@dataclass
class Mood:
    """Per-agent SA and emotion state; `update` advances it by one decision."""

    window: int
    """Decisions over which SA must rise to count as improving."""
    gamma: float = _DEFAULTS.sa_gamma
    """Discount of the SA sum per decision (eq. 6.3)."""
    model: str = _DEFAULTS.emotion_model
    """Emotion model: stall | peak-drop | sa-level."""
    gain: float = _DEFAULTS.emotion_gain
    """peak-drop: kappa in e = min(1, exp(kappa * SA drop) - 1)."""
    stall_time: float = _DEFAULTS.emotion_stall_time
    """stall: T (s), the stall-clock time at which e reaches 1."""
    sa_threshold: float = _DEFAULTS.emotion_sa_threshold
    """stall: the clock runs only while SA is below this."""
    sa_calm: float = _DEFAULTS.emotion_sa_calm
    """sa-level: the SA at and above which e = 0."""
    drain_rate: float = _DEFAULTS.emotion_drain_rate
    """stall: seconds of stall clock drained per second of improving SA."""
    min_gain: float = _DEFAULTS.emotion_min_gain
    """stall: SA must rise by more than this over `window` decisions to count as
    improving."""
    dt: float = 0.1
    """Time of one decision (s)."""
    sa: float = 0.0
    """Self-awareness in [0, 1]."""
    reference: float = 0.0
    """peak-drop: SA level the drop is measured from (follows SA while it improves)."""
    stall: float = 0.0
    """stall: the stall clock W (s)."""
    emotion: float = 0.0
    """Emotion in [0, 1]."""
    history: deque = field(default_factory=deque)
    """The last window + 1 SA values."""

    def __post_init__(self):
        # bounded, so an append drops the value that has left the window
        self.history = deque(self.history, maxlen=self.window + 1)
        if self.model == "sa-level":  # a new agent's SA is 0: its spawn step is noisy too
            self.emotion = self._sa_level(self.sa)

    def _sa_level(self, sa: float) -> float:
        calm = self.sa_calm
        return 0.0 if sa >= calm else 2.0 ** (1.0 - sa / calm) - 1.0

    @classmethod
    def of(cls, cfg: DriveConfig, dt: float) -> Mood:
        """The mood of a new agent under a `sumo_nets.config.DriveConfig`."""
        return cls(cfg.emotion_window, gamma=cfg.sa_gamma, model=cfg.emotion_model,
                   gain=cfg.emotion_gain, stall_time=cfg.emotion_stall_time,
                   sa_threshold=cfg.emotion_sa_threshold, sa_calm=cfg.emotion_sa_calm,
                   drain_rate=cfg.emotion_drain_rate,
                   min_gain=cfg.emotion_min_gain, dt=dt)

    # Runs for every agent at every decision: locals and conditionals rather than
    # attribute reads and min/max calls (each conditional picks what min/max would).
    def update(self, r_speed: float) -> None:
        """One decision with speed term `r_speed` in [0, 1]: SA, then emotion."""
        gamma, window = self.gamma, self.window
        sa = self.sa = gamma * self.sa + (1.0 - gamma) * float(r_speed)
        if self.model == "sa-level":
            self.emotion = self._sa_level(sa)
            return
        history = self.history
        history.append(sa)
        held = len(history)
        past = history[0] if held > window else 0.0
        if self.model == "peak-drop":
            if sa > past:
                self.reference = sa
                self.emotion = 0.0
            else:
                # (np.expm1, not math.expm1: numpy's own kernels may differ in the last bit)
                drop = max(self.reference - sa, 0.0)
                self.emotion = float(min(1.0, np.expm1(self.gain * drop)))
            return
        # SA before the first decision is 0: a young agent's rise is measured from there,
        # over the decisions it has had
        span = window if held > window else held
        stall, stall_time = self.stall, self.stall_time
        if sa - past > self.min_gain * span / window:
            stall -= self.drain_rate * self.dt
            if not stall > 0.0:
                stall = 0.0
        elif sa < self.sa_threshold:
            stall += self.dt
            # capped: a long wait must not take minutes of progress to forgive
            if stall_time < stall:
                stall = stall_time
        self.stall = stall
        # (a clock summed from dt steps may end a hair short of T)
        self.emotion = 1.0 if stall >= stall_time - 1e-9 else 2.0 ** (stall / stall_time) - 1.0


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
