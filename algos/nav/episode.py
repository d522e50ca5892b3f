"""One navigation episode with a `NavNet`, and the A3C loss over it.

Training steps are at most 50, the A3C rollout length, so one rollout is one episode and
the update happens when it ends: bootstrapped from V of the final state on truncation
(never on Stop, which terminates). SAVN adapts the acting parameters every
``savn_interval`` steps, at most ``savn_steps`` times per episode, with its learned loss on
the steps since the last adaptation; at training time the adaptation is second order, so
the A3C loss of the whole episode reaches the initial parameters and the learned loss.
ForeSI imagines its sub-goal once per episode from the first state and the target.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch.func import functional_call

from algos.nav.config import A3CParams
from algos.nav.foresi import imagine, select_subgoal
from algos.nav.model import CRITIC_PREFIXES, N_ACTIONS, NavNet
from algos.nav.savn import adapted_names, inner_step


@dataclass
class Episode:
    """What one episode produced; `loss` only when run for training."""

    success: bool
    """Whether it ended with a successful Stop."""
    steps: int
    """Actions taken, the final Stop included."""
    reward: float
    """Undiscounted return."""
    shortest: int
    """L*: the fewest actions to success from the start, Stop included (for SPL)."""
    room_type: str
    """Room type of its scene."""
    scene: int
    """Scene index."""
    target: str
    """Target category."""
    rewards: list[float] = field(default_factory=list)
    """Reward per step."""
    values: np.ndarray | None = None
    """V(s_t) per step (after the episode, no adaptation)."""
    loss: torch.Tensor | None = None
    """The episode's training loss (only when run for training)."""
    logs: dict[str, float] = field(default_factory=dict)
    """Loss parts and method statistics for progress.csv."""
    subgoal: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None
    """ForeSI: (first state s0, target g, the imagined sub-goal ŝ) for the buffer."""
    inner_steps: int = 0
    """SAVN's inner adaptations taken in the episode."""


def _feat(obs: dict) -> torch.Tensor:
    return torch.from_numpy(np.asarray(obs["features"], np.float32)).unsqueeze(0)


def run_episode(model: NavNet, env, obs: dict, info: dict, rng: torch.Generator, hp: A3CParams,
                *, train: bool, sigma2: float = 0.0, greedy: bool = False,
                values: bool = False) -> Episode:
    """Play the episode that `env.reset` just started (its `obs`, `info`). `train` attaches
    its loss (`Episode.loss`); `values` (or `train`) fills `Episode.values`."""
    if "savn" in model.parts:
        return _play_savn(model, env, obs, info, rng, hp, train, sigma2, greedy)
    with torch.no_grad():
        rec = act_episode(model, env, obs, info, rng, sigma2, greedy)
    if train:
        loss, _ = replay_loss(model, [rec], hp)
        rec.episode.loss = loss
    elif values:
        with torch.no_grad():
            replay_loss(model, [rec], hp, values_only=True)
    return rec.episode


def replay_loss(model: NavNet, records: list[EpisodeRecord], hp: A3CParams, *,
                values_only: bool = False):
    """The summed A3C loss of a rollout's episodes, replayed as one padded batch: a single
    LSTM call computes every step's hidden state and, in backward, every weight gradient
    at once (per-step batch-1 gradients and per-call overheads are what make CPU BPTT slow).
    Sets each record's `episode.values`, `.logs` and ForeSI's `.subgoal`."""
    lengths = [len(r.feats) for r in records]
    T, B = max(lengths), len(records)
    feats = torch.zeros(T, B, records[0].feats[0].shape[1])
    prev = torch.full((T, B), N_ACTIONS, dtype=torch.long)
    target = torch.cat([r.target for r in records]).expand(T, B)
    for b, r in enumerate(records):
        feats[: lengths[b], b] = torch.cat(r.feats)
        prev[: lengths[b], b] = torch.tensor(r.prev)
    H = model.replay(feats.reshape(T * B, -1), target.reshape(-1), prev.reshape(-1), batch=B)
    total = torch.zeros(())
    for b, r in enumerate(records):
        ep, n = r.episode, lengths[b]
        h, f, tg = H[:n, b], feats[:n, b], target[:n, b]
        v = model(h, f, tg, part="values")
        ep.values = v[: ep.steps].detach().numpy().copy()
        if values_only:
            continue
        sub = None if r.subgoal is None else r.subgoal.expand(ep.steps, -1)
        logp_all = F.log_softmax(model(h[: ep.steps], sub, part="act"), dim=1)
        logps = logp_all.gather(1, torch.tensor(r.actions)[:, None])[:, 0]
        ents = -(logp_all.exp() * logp_all).sum(1)
        loss, ep.logs = a3c_loss(logps, ents, v, ep.rewards, r.terminated, hp)
        total = total + loss
        if r.subgoal is not None and ep.success:
            ep.subgoal = _subgoal(model, h.detach(), ep.steps, r)
    return total, records


@dataclass
class EpisodeRecord:
    """What acting recorded of one episode for `replay_loss` (SAVN's episodes carry their
    loss already and record the episode only)."""

    episode: Episode
    """The episode's outcome (its loss, for SAVN)."""
    target: torch.Tensor
    """Target category index, shape (1,)."""
    feats: list = field(default_factory=list)
    """Features of every state, the last included."""
    prev: list = field(default_factory=list)
    """Previous action of every state."""
    actions: list = field(default_factory=list)
    """Action taken in every state."""
    terminated: bool = False
    """Ended by Stop (no bootstrap) rather than by the step limit."""
    subgoal: torch.Tensor | None = None
    """ForeSI: the imagined sub-goal the actor saw."""
    s0: torch.Tensor | None = None
    """ForeSI: the first state's features (the generator's input)."""
    g: torch.Tensor | None = None
    """ForeSI: the target's embedding (the generator's input)."""


def _sample(logits: torch.Tensor, rng: torch.Generator, greedy: bool):
    logp_all = F.log_softmax(logits, dim=1)
    p = logp_all.exp()
    if greedy:
        a = int(p.argmax())
    else:  # inverse CDF: a quarter of torch.multinomial's cost at batch 1
        u = torch.rand((), generator=rng)
        a = min(int((p.detach().cumsum(1)[0] < u).sum()), p.shape[1] - 1)
    return a, logp_all, p


def act_episode(model, env, obs, info, rng, sigma2: float = 0.0,
                greedy: bool = False) -> EpisodeRecord:
    """Play an episode without autograd, recording what the replay needs."""
    rec = EpisodeRecord(None, torch.tensor([int(obs["target"])]))
    h, c = model.initial_state()
    prev, rewards = N_ACTIONS, []
    goal = model.goal_input(rec.target)
    prev_t = [torch.tensor([a]) for a in range(N_ACTIONS + 1)]
    terminated = truncated = False
    while not (terminated or truncated):
        f = _feat(obs)
        rec.feats.append(f)
        rec.prev.append(prev)
        h, c = model._encode(f, rec.target, prev_t[prev], h, c, goal)
        if "foresi" in model.parts and rec.subgoal is None:
            rec.s0, rec.g, rec.subgoal = _imagine(model, h, rec.target, sigma2, rng)
        a, _, _ = _sample(model._act(h, rec.subgoal), rng, greedy)
        rec.actions.append(a)
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(float(r))
        prev = a
    if truncated:  # the state after the last action, for the bootstrap value
        rec.feats.append(_feat(obs))
        rec.prev.append(prev)
    rec.terminated = terminated
    rec.episode = _episode(info, rewards, 0)
    return rec


def _episode(info: dict, rewards: list[float], inner: int) -> Episode:
    return Episode(success=bool(info["success"]), steps=len(rewards), reward=float(sum(rewards)),
                   shortest=int(info["shortest_path"]), room_type=info["room_type"],
                   scene=int(info["scene"]), target=info["target"], rewards=rewards,
                   inner_steps=inner)


def random_episode(env, rng: torch.Generator) -> Episode:
    """The uniform-random baseline on the episode that `env.reset` just started."""
    rewards, done = [], False
    while not done:
        _, r, term, trunc, info = env.step(int(torch.randint(N_ACTIONS, (1,), generator=rng)))
        rewards.append(float(r))
        done = term or trunc
    return _episode(info, rewards, 0)


def _imagine(model, h, target, sigma2, rng):
    s0, g = h.detach(), model.word_vectors(target).detach()
    return s0, g, imagine(model.generator, s0, g, sigma2, rng)


def _subgoal(model, H, steps, rec):
    """Algorithm 1: the state of maximal attention at the last step joins the buffer."""
    _, alphas = model.attention.forward_all(H[:steps])
    return rec.s0[0], rec.g[0], select_subgoal(H[:steps], alphas[steps - 1][:steps])


def _play_savn(model, env, obs, info, rng, hp, train, sigma2, greedy) -> Episode:
    """SAVN steps with autograd: the inner steps need the graph of the steps they adapt on."""
    params = dict(model.named_parameters())
    adapted = adapted_names(model, CRITIC_PREFIXES)

    def call(*args, part):
        return functional_call(model, params, args, {"part": part})

    target = torch.tensor([int(obs["target"])])
    h, c = model.initial_state()
    prev = torch.tensor([N_ACTIONS])
    feats, hs, logps, ents, probs, rewards = [], [], [], [], [], []
    subgoal = s0 = g = None
    inner, since = 0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        f = _feat(obs)
        h, c = call(f, target, prev, h, c, part="encode")
        if "foresi" in model.parts and subgoal is None:
            s0, g, subgoal = _imagine(model, h, target, sigma2, rng)
        a, logp_all, p = _sample(call(h, subgoal, part="act"), rng, greedy)
        feats.append(f)
        hs.append(h)
        logps.append(logp_all[0, a])
        ents.append(-(p * logp_all).sum())
        probs.append(p)
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(float(r))
        prev = torch.tensor([a])
        since += 1
        if since == hp.savn_interval and inner < hp.savn_steps and not (terminated or truncated):
            params = _adapt(model, params, adapted, hs[-since:], probs[-since:], hp, train)
            if not train:  # at test time the adaptation is first order: cut the graph
                h, c = h.detach(), c.detach()
            inner, since = inner + 1, 0
        elif not train and inner >= hp.savn_steps:
            h, c = h.detach(), c.detach()
    ep = _episode(info, rewards, inner)
    H, Fe = torch.cat(hs), torch.cat(feats)
    if truncated:  # bootstrap: the state after the last action
        f = _feat(obs)
        hT, _ = call(f, target, prev, h, c, part="encode")
        H, Fe = torch.cat([H, hT]), torch.cat([Fe, f])
    tg = target.expand(len(H))
    values = model(H if train else H.detach(), Fe, tg, part="values")
    ep.values = values[: ep.steps].detach().numpy().copy()
    if train:
        ep.loss, ep.logs = a3c_loss(torch.stack(logps), torch.stack(ents), values, rewards,
                                    terminated, hp)
        if subgoal is not None and ep.success:
            rec = EpisodeRecord(ep, target, s0=s0, g=g)
            ep.subgoal = _subgoal(model, H.detach(), ep.steps, rec)
    return ep


def _adapt(model, params, adapted, hs, probs, hp, train):
    loss = model.learned_loss(torch.cat(hs), torch.cat(probs))
    new = inner_step(loss, params, adapted, hp.savn_lr, create_graph=train)
    if not train:
        new = {k: v.detach().requires_grad_(k in adapted) for k, v in new.items()}
    return new


def a3c_loss(logps: torch.Tensor, entropies: torch.Tensor, values: torch.Tensor,
             rewards: list[float], terminated: bool, hp: A3CParams):
    """A3C's loss (summed over steps, as SAVN): policy gradient with GAE(γ, τ), entropy
    bonus, 0.5·(R − V)². `values` holds V(s_0..s_{T-1}) plus V(s_T) on truncation."""
    T = len(rewards)
    v = values[:T]
    v_next = torch.zeros(()) if terminated else values[T].detach()
    r = torch.tensor(rewards, dtype=torch.float32)
    returns = torch.empty(T)
    adv = torch.empty(T)
    R, gae = v_next, torch.zeros(())
    vd = torch.cat([v.detach(), v_next.reshape(1)])
    for t in range(T - 1, -1, -1):
        R = r[t] + hp.gamma * R
        returns[t] = R
        delta = r[t] + hp.gamma * vd[t + 1] - vd[t]
        gae = gae * hp.gamma * hp.tau + delta
        adv[t] = gae
    value_loss = 0.5 * ((returns - v) ** 2).sum()
    policy_loss = -(logps * adv).sum() - hp.entropy * entropies.sum()
    total = policy_loss + hp.value_coef * value_loss
    logs = {"policy_loss": float(policy_loss.detach()), "value_loss": float(value_loss.detach()),
            "entropy": float(entropies.detach().mean())}
    return total, logs
