"""Rollout workers for driving: one libsumo simulation per process, one batched policy
forward per env step for all of a worker's agents, parameters shared by every agent.

A worker keeps its env running across rollout fragments (an env episode is thousands of
decisions; a fragment a few hundred). Each fragment is a time-major table of agent-steps
(agents interleaved); a trajectory segment ends with ``terminated`` (success, crash,
off-route), ``truncated`` at the env's episode cut, or ``truncated`` at the fragment end.
``next_values`` already holds V(o_{t+1}): the agent's next row's value inside a segment,
V(final observation) at a truncation (the bootstrap), 0 at a termination.

For NePO the worker also records joint pairs (o_i(t), a_i(t), SA_j(t+H)) for neighbours
j of i at time t that still drive, with the acting policy's Gaussian at o_i (for the
marginal a′ ~ π(·|o_i), see ``algos.nepo``). A pair is resolved H decisions later, or on
the step j terminates (crash, success, off-route) with j's SA at its end: those are the
events the term is about, so they are kept. Pairs still pending when j leaves by its life
cap or the env episode's cut are dropped (SA_j(t+H) is never observed). SA is read from ``infos``.

The worker reads the env through the PettingZoo API only: ``reset``, ``step``, ``agents``
and the info fields `sumo_nets.env.DrivingEnv` documents (an agent's episode record,
neighbours, the neighbourhood reward, the critic-only ``central`` features, SA).

``algos.drive.pool`` runs collectors in separate processes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from algos.copo import lcf_input
from algos.drive.rollout import ended_records, trajectory_row
from algos.nepo import PAIR_FIELDS
from algos.policy import ActorCritic, NumpyForward

# Salts of a worker's seed streams (SeedSequence entropy beside the episode index), far
# above any episode count so no stream meets an env episode's reset seed.
ACTION_NOISE_SALT = 10**6
"""Torch generator of the action noise of training rollouts."""
LCF_SALT = 2 * 10**6
"""Numpy generator of CoPO's per-agent LCF draws, NePO's neighbour picks and the
benchmark's random actions."""
EVAL_ACTION_SALT = 3 * 10**6
"""Torch generator of an evaluation episode's sampled actions, seeded by the episode's env
seed alone, so the records do not depend on which worker ran it or how many there were."""
EPISODE_KEY_STRIDE = 10**6
"""Trajectory keys: agent index within the env episode + stride x the worker's episode
(more agent ids than this in one env episode would collide)."""


@dataclass
class PolicySpec:
    """How to build the shared actor-critic and its critic-only (central) features."""

    obs_dim: int
    """Actor input size: the env observation without neighbours' SA."""
    act_dim: int = 2
    """Action size."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of actor and critic."""
    value_heads: tuple[str, ...] = ("ego",)
    """Critic heads (CoPO: ego, neighbour, global)."""
    central: str = "none"
    """Critic-only features, the env's ``infos[agent]["central"]``: none | nbr_sa
    (neighbours' SA, NePO) | nbr_mean (mean neighbour observation and neighbour count:
    IPPO's centralised value option); the env runs with the same ``central`` option."""
    central_dim: int = 0
    """Size of the critic-only features."""
    init_log_std: float = 0.0
    """Initial log std of the Gaussian before tanh."""
    lcf_obs: bool = False
    """CoPO: the input ends with the agent's LCF as (φ+1)/2 (``obs_dim`` counts it), so
    one policy can act selfishly or pro-socially on the φ it is given."""


def build_policy(spec: PolicySpec) -> ActorCritic:
    return ActorCritic(spec.obs_dim, spec.act_dim, spec.hidden, spec.value_heads,
                       spec.central_dim, spec.init_log_std)


def episode_seed(seed: int, worker: int, episode: int) -> int:
    """Reset seed of a worker's k-th env episode: every draw flows from the run's seed."""
    return int(np.random.SeedSequence([seed, worker, episode]).generate_state(1)[0])


@dataclass
class Fragment:
    """One worker's rollout fragment (time-major rows, one per agent-step)."""

    obs: np.ndarray
    """(n, obs_dim) observations the actor saw (CoPO: ending with (φ+1)/2)."""
    raw: np.ndarray
    """(n, act_dim) pre-tanh actions (the env got tanh(raw))."""
    eps: np.ndarray
    """Standard-normal noise of the action: raw = mean + std·eps (reparameterisation)."""
    log_prob: np.ndarray
    """(n,) log-probability of raw under the acting policy."""
    values: np.ndarray
    """(n, heads) V(o_t) per critic head."""
    next_values: np.ndarray
    """(n, heads) V(o_{t+1}): next row's value, the bootstrap at a truncation, 0 at a
    termination."""
    rewards: np.ndarray
    """(n, 3): own reward, mean neighbours' reward (0 without neighbours), mean reward."""
    phi: np.ndarray
    """(n,) CoPO's LCF φ of the row's agent (0 for the other methods)."""
    keys: np.ndarray
    """(n,) trajectory key: one per agent life within the worker."""
    terminated: np.ndarray
    """(n,) the agent's episode ended (success, crash, off-route)."""
    truncated: np.ndarray
    """(n,) the segment was cut (episode cut or fragment end) and is bootstrapped."""
    central: np.ndarray | None
    """(n, central_dim) critic-only features, None without."""
    env_steps: int
    """Env steps taken for the fragment."""
    finished_returns: list[float] = field(default_factory=list)
    """Returns of agent-episodes that ended during the fragment."""
    episodes: list[list[dict]] = field(default_factory=list)
    """Agent records (``infos[agent]["record"]``) of each env episode completed during the
    fragment, in the order the agents ended."""
    pairs: dict[str, np.ndarray] = field(default_factory=dict)
    """NePO joint pairs (``algos.nepo.PAIR_FIELDS``): obs (m, obs_dim); raw, eps, and the
    acting policy's pre-tanh mean and std (m, act_dim); sa (m,)."""
    worker_episode: int = 0
    """Index of the worker's env episode running at the end of the fragment."""


class Collector:
    """Runs one env and the shared policy (inside a worker process or in-process)."""

    def __init__(self, scenario: str, env_options: dict, spec: PolicySpec, seed: int,
                 worker: int, episode0: int = 0, mi_horizon: int = 0,
                 mi_pairs_per_step: int = 1) -> None:
        from sumo_nets import make_env

        torch.set_num_threads(1)
        # one BLAS thread too (process-wide, as torch's setting): OpenBLAS's threads made
        # the rollout's small products (`NumpyForward`) 5-14x slower, the other core busy
        threadpool_limits(1, user_api="blas")
        self.env = make_env(scenario, **env_options)
        self.spec = spec
        self.policy = build_policy(spec)
        # the training rollouts' forward (`run_episode` keeps torch's, so evaluations
        # replay the records they made)
        self.forward = NumpyForward({k: v.numpy() for k, v in self.policy.state_dict().items()})
        self.seed, self.worker, self.episode = seed, worker, episode0
        self.gen = torch.Generator().manual_seed(
            episode_seed(seed, worker, ACTION_NOISE_SALT + episode0))
        self.rng = np.random.default_rng(episode_seed(seed, worker, LCF_SALT + episode0))
        self.mi_horizon, self.mi_pairs = mi_horizon, mi_pairs_per_step
        self.lcf = (0.0, 0.0)
        self.obs: dict = {}
        self.infos: dict = {}
        self.t = 0
        """Decisions of the running env episode."""
        self.records: list[dict] = []
        """Records of the agents that ended so far in the running env episode."""

    # ---- helpers ------------------------------------------------------------------
    def _reset(self) -> None:
        self.obs, self.infos = self.env.reset(seed=episode_seed(self.seed, self.worker,
                                                                self.episode))
        self.t = 0
        self.records = []
        self.phi: dict[str, float] = {}
        self.key_of: dict[str, int] = {}
        self.pending: dict[str, deque] = {}
        """NePO: per neighbour j, its unresolved pairs (target step, pair), oldest first."""
        self.ret_of: dict[str, float] = {}

    def _step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """``env.step`` plus the episode book-keeping the env's infos carry."""
        out = self.env.step(actions)
        self.t += 1
        self.records += ended_records(out[4])
        return out

    def _central(self, agents: list[str], infos: dict) -> np.ndarray | None:
        """The env's critic-only features of `agents`, stacked (None without)."""
        if self.spec.central == "none":
            return None
        return np.stack([infos[a]["central"] for a in agents])

    def _inputs(self, agents: list[str], obs: dict, phi: dict[str, float] | float) -> np.ndarray:
        """The policy's input rows of `agents`: the env observation and, for CoPO, the
        agent's LCF as (φ+1)/2 (`phi`: φ per agent, or one φ for all)."""
        x = np.stack([obs[a] for a in agents]).astype(np.float32)
        if not self.spec.lcf_obs:
            return x
        phis = [phi[a] for a in agents] if isinstance(phi, dict) else [phi] * len(agents)
        col = lcf_input(np.asarray(phis, np.float32))[:, None]
        return np.concatenate([x, col], axis=1)

    def load(self, params: dict[str, np.ndarray], lcf: tuple[float, float]) -> None:
        self.policy.load_state_dict({k: torch.as_tensor(v) for k, v in params.items()})
        self.forward = NumpyForward(params)
        self.lcf = lcf

    # ---- training rollouts ----------------------------------------------------------
    def collect(self, agent_steps: int) -> Fragment:
        """Run the env until ``agent_steps`` agent-steps are recorded (whole env steps)."""
        if not self.obs:
            self._reset()
        cols: dict[str, list] = {k: [] for k in ("obs", "raw", "eps", "log_prob", "values",
                                                "rewards", "phi", "keys", "term", "trunc",
                                                "central")}
        next_v: list[np.ndarray] = []
        last_row: dict[str, int] = {}
        frag = Fragment(*([None] * 12), env_steps=0)  # type: ignore[arg-type]
        pairs: dict[str, list] = {k: [] for k in PAIR_FIELDS}
        rows = 0
        while rows < agent_steps:
            if not self.env.agents:
                self.episode += 1
                self._reset()
            agents = list(self.env.agents)
            for a in agents:  # φ before the forward: the actor observes it
                if a not in self.phi:
                    mu, sigma = self.lcf
                    self.phi[a] = float(np.clip(mu + sigma * self.rng.standard_normal(), -1, 1))
                    self.key_of[a] = len(self.key_of)
            full = self._inputs(agents, self.obs, self.phi)
            central = self._central(agents, self.infos)
            eps_np = torch.randn((len(agents), self.spec.act_dim), generator=self.gen).numpy()
            # the one batched forward of this env step
            mean, raw_np, logp, values = self.forward.act(full, eps_np, central)
            for i, a in enumerate(agents):
                if a in last_row:
                    next_v[last_row[a]] = values[i]
            if self.mi_horizon > 0:
                self._queue_pairs(agents, full, raw_np, eps_np, mean,
                                  np.broadcast_to(self.forward.std, mean.shape))
            obs2, rew, term, trunc, infos2 = self._step(
                dict(zip(agents, np.tanh(raw_np), strict=True)))
            frag.env_steps += 1
            r = [float(rew[a]) for a in agents]
            r_mean = sum(r) / len(r)
            zero = np.zeros(values.shape[1], np.float32)  # replaced, never mutated
            boot: list[tuple[int, str]] = []
            for i, a in enumerate(agents):
                row = rows + i
                cols["rewards"].append((r[i], infos2[a]["neighbour_reward"], r_mean))
                cols["term"].append(bool(term[a]))
                cols["trunc"].append(bool(trunc[a]) and not term[a])
                next_v.append(zero)
                last_row.pop(a, None)
                self.ret_of[a] = self.ret_of.get(a, 0.0) + r[i]
                if term[a] or trunc[a]:
                    frag.finished_returns.append(self.ret_of.pop(a))
                    if not term[a]:
                        boot.append((row, a))
                else:
                    last_row[a] = row
            cols["obs"].append(full)
            cols["raw"].append(raw_np)
            cols["eps"].append(eps_np)
            cols["log_prob"].append(logp)
            cols["values"].append(values)
            cols["phi"].append([self.phi[a] for a in agents])
            cols["keys"].append([self.key_of[a] + EPISODE_KEY_STRIDE * self.episode
                                 for a in agents])
            if central is not None:
                cols["central"].append(central)
            rows += len(agents)
            if boot:
                self._bootstrap(boot, obs2, infos2, next_v)
            if self.mi_horizon > 0:
                self._resolve_pairs(infos2, term, pairs)
            self.obs, self.infos = obs2, infos2
            if not self.env.agents:
                frag.episodes.append(self.records)
        # fragment end: every live agent's segment is cut here and bootstrapped
        cut = list(last_row.items())
        trunc_col = np.array(cols["trunc"], dtype=bool)
        for _a, row in cut:
            trunc_col[row] = True
        if cut:
            self._bootstrap([(row, a) for a, row in cut], self.obs, self.infos, next_v)
        frag.obs = np.concatenate(cols["obs"])
        frag.raw = np.concatenate(cols["raw"])
        frag.eps = np.concatenate(cols["eps"])
        frag.log_prob = np.concatenate(cols["log_prob"])
        frag.values = np.concatenate(cols["values"])
        frag.next_values = np.stack(next_v)
        frag.rewards = np.array(cols["rewards"], dtype=np.float64)
        frag.phi = np.concatenate([np.asarray(p, np.float32) for p in cols["phi"]])
        frag.keys = np.concatenate([np.asarray(k, np.int64) for k in cols["keys"]])
        frag.terminated = np.array(cols["term"], dtype=bool)
        frag.truncated = trunc_col
        frag.central = np.concatenate(cols["central"]) if cols["central"] else None
        frag.pairs = {k: np.asarray(v, np.float32) for k, v in pairs.items()} \
            if pairs["sa"] else {}
        frag.worker_episode = self.episode
        return frag

    def _bootstrap(self, items: list[tuple[int, str]], obs: dict, infos: dict,
                   next_v: list[np.ndarray]) -> None:
        """V(final observation) of truncated segments: one batched critic forward."""
        aids = [a for _, a in items]
        x = self._inputs(aids, obs, self.phi)
        v = self.forward.values(x, self._central(aids, infos))
        for (row, _), value in zip(items, v, strict=True):
            next_v[row] = value

    def _queue_pairs(self, agents: list[str], x: np.ndarray, raw: np.ndarray, eps: np.ndarray,
                     mean: np.ndarray, std: np.ndarray) -> None:
        """Queue (o_i, a_i, π_i's mean and std) for up to ``mi_pairs`` neighbours j of each
        agent, due at t + H."""
        target = self.t + self.mi_horizon
        acting = set(agents)
        for i, a in enumerate(agents):
            # a neighbour that ended in the previous step is listed but no longer drives:
            # a_i(t) cannot affect it
            nbrs = [j for j in self.infos[a]["neighbours"] if j != a and j in acting]
            if not nbrs:
                continue
            take = self.rng.permutation(len(nbrs))[: self.mi_pairs]
            for k in take:
                self.pending.setdefault(nbrs[int(k)], deque()).append(
                    (target, (x[i], raw[i], eps[i], mean[i], std[i])))

    def _resolve_pairs(self, infos: dict, term: dict, pairs: dict[str, list]) -> None:
        """Pairs due now, and all pairs of neighbours that terminated in this step, with
        their SA of this step (for a terminated j, its SA at its end)."""
        for j in list(self.pending):
            queue = self.pending[j]
            if j not in infos:  # gone (its life cap or the cut): SA_j(t+H) is never seen
                del self.pending[j]
                continue
            ended = bool(term.get(j, False))
            sa = infos[j]["sa"]
            while queue and (ended or queue[0][0] <= self.t):
                _, fields = queue.popleft()
                for name, value in zip(PAIR_FIELDS[:-1], fields, strict=True):
                    pairs[name].append(value)
                pairs["sa"].append(sa)
            if not queue:
                del self.pending[j]

    # ---- benchmark --------------------------------------------------------------------
    def random_steps(self, agent_steps: int) -> tuple[int, float]:
        """Env-only speed: uniform random actions for ``agent_steps`` agent-steps (whole
        env steps, resetting as needed); returns (agent-steps done, seconds)."""
        import time

        if not self.obs:
            self._reset()
        done, t0 = 0, time.perf_counter()
        while done < agent_steps:
            if not self.env.agents:
                self.episode += 1
                self._reset()
            agents = list(self.env.agents)
            acts = self.rng.uniform(-1.0, 1.0, (len(agents), 2)).astype(np.float32)
            self.obs, _r, _te, _tr, self.infos = self._step(dict(zip(agents, acts,
                                                                     strict=True)))
            done += len(agents)
        return done, time.perf_counter() - t0

    # ---- evaluation -------------------------------------------------------------------
    def run_episode(self, seed: int, deterministic: bool = True,
                    trajectory_every: int = 0) -> tuple[list[dict], list[dict]]:
        """One whole env episode with the actor alone; (agent rows, trajectory rows).

        A CoPO actor observes every agent's LCF as the mean μ of the loaded distribution
        (``load``'s ``lcf``), as the CoPO reference implementation evaluates its published
        checkpoints: ``copo_code/copo/eval/get_policy_function.py`` appends (μ+1)/2 and
        ``evaluate_population.py`` refuses to draw φ from N(μ, σ) instead ("not using
        use_distributional_svo will be better"). The σ only serves to explore φ in
        training.

        Not ``deterministic``: actions are sampled, as the thesis evaluates ("agents take
        actions sampled from their individual policies") and as the reference's
        ``get_policy_function`` does by default, from a generator seeded by ``seed``
        alone."""
        obs, infos = self.env.reset(seed=seed)
        self.obs = {}  # a later collect() starts a fresh episode
        gen = torch.Generator().manual_seed(episode_seed(seed, 0, EVAL_ACTION_SALT))
        records: list[dict] = []
        traj: list[dict] = []
        t = 0
        while self.env.agents:
            agents = list(self.env.agents)
            if trajectory_every and t % trajectory_every == 0:
                traj += [trajectory_row(a, t, infos[a]) for a in agents]
            x = torch.as_tensor(self._inputs(agents, obs, self.lcf[0]))
            with torch.no_grad():
                dist = self.policy.distribution(x)
                act = dist.mode if deterministic else dist.sample(gen)[0]
            obs, _r, _te, _tr, infos = self.env.step(dict(zip(agents, act.numpy(),
                                                               strict=True)))
            t += 1
            records += ended_records(infos)
        return records, traj

    def close(self) -> None:
        self.env.close()
