"""`Agent`: a `NavNet` acting in n envs at once, one batched forward per env step.

It holds every env's recurrent state and resets a row where a new episode starts: the
LSTM state, the previous action, SAVN's inner-step updates (`savn.Deltas`) and ForeSI's
imagined sub-goal, made from the first state of the episode and its target (eq 5.6);
Ours-INT (`model.INTERVAL_METHODS`) imagines again every `subgoal_interval` steps, from
that step's state.

SAVN: every `savn_interval` steps of an episode, at most `savn_steps` times, the envs due
take an inner step on the learned loss of their last `savn_interval` steps: the gradient
of that loss with respect to the weights those steps used, as eq 4.1, from every adapted
map's inputs and outputs in those steps. In training the acting steps themselves record
them (their graph is the one the policy loss goes back through, so the update stays in
it: second order, the policy loss of later steps reaches the learned loss and the shared
weights through the update). Where the window began before the rollout's truncated-BPTT
cut, where few envs are due (`RECORDED_SHARE`), or at test time, its steps are replayed
for just the envs due from the state that entered the window (the ring of the last
steps' inputs) instead; at test time the replay starts from a detached state and the
update is detached (first order). Both give the same update (the replayed steps compute
what the acting steps computed).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from algos.nav.config import A3CParams
from algos.nav.foresi import imagine, perturb, random_subgoal
from algos.nav.lstm_chain import Chain
from algos.nav.model import CRITIC_PREFIXES, INTERVAL_METHODS, NO_ACTION, NavNet
from algos.nav.savn import Deltas

RECORDED_SHARE = 0.5
"""SAVN in training: an inner step is taken through the acting steps' record of its window
when at least this share of the envs is due, else its window is replayed for those alone
(the record's gradient runs over every env's rows; early in training most episodes end
before their first inner step)."""


@dataclass
class _Entered:
    """One step's inputs and the state that entered it (SAVN's window replay)."""

    features: torch.Tensor
    prev: torch.Tensor
    drop: torch.Tensor | None
    h: torch.Tensor
    c: torch.Tensor


@dataclass
class _Recorded:
    """One acting step's adapted-map (input, output) pairs, state and logits, in the
    graph of the current rollout (SAVN's window without a replay)."""

    maps: dict[str, list]
    h: torch.Tensor
    logits: torch.Tensor


class Agent:
    """The acting state of n envs (see the module docstring)."""

    def __init__(self, model: NavNet, n: int, hp: A3CParams, *, train: bool,
                 sigma2: float = 0.0, recorded_share: float = RECORDED_SHARE):
        """recorded_share: see `RECORDED_SHARE` (0: every window the acting steps
        recorded is taken from them; inf: every window is replayed; the same updates)."""
        self.model, self.n, self.hp, self.train = model, n, hp, train
        self.recorded_share = recorded_share
        self.device = model.device
        self.h, self.c = model.initial_state(n)
        self.prev = torch.full((n,), NO_ACTION, dtype=torch.long, device=self.device)
        self.savn = "savn" in model.parts
        self.foresi = "foresi" in model.parts
        self.sigma2 = sigma2
        """ForeSI: the noise variance of new episodes' imagined sub-goals (eq 5.7)."""
        self.dropout = hp.dropout if train else 0.0
        self.clock = 0
        """Steps taken (`collect`'s aligned episode starts count on it)."""
        self.goal_table = None  # without SAVN, the target input of every category
        self.chain = Chain()  # the recurrence since the last `detach` (not SAVN's)
        self.interval = hp.subgoal_interval if model.method in INTERVAL_METHODS else 0
        """ForeSI: steps between an episode's sub-goals (0: one, at its first state)."""
        if self.foresi:
            self.subgoal = torch.zeros(n, model.actor.in_features - self.h.shape[1],
                                       device=self.device)
            self.s0 = torch.zeros_like(self.h)
            self.g = torch.zeros(n, 512, device=self.device)
            self.age = torch.zeros(n, dtype=torch.long, device=self.device)
            """Observations of each env's episode taken so far."""
        else:
            self.subgoal = None
        if self.savn:
            self.deltas = Deltas.for_model(model, n, hp.savn_steps, hp.savn_interval,
                                           CRITIC_PREFIXES)
            self.since = torch.zeros(n, dtype=torch.long, device=self.device)
            self.inner = torch.zeros(n, dtype=torch.long, device=self.device)
            self.ring: deque[_Entered] = deque(maxlen=hp.savn_interval)
            self.recorded: deque[_Recorded | None] = deque(maxlen=hp.savn_interval)
            self.replays = 0
            """Inner steps that replayed their window (it began before a cut, or fewer
            than `recorded_share` of the envs were due, or at test time)."""
        else:
            self.deltas = None

    # ---- rollout boundaries -------------------------------------------------------------
    def detach(self) -> None:
        """Cut the graph at a rollout boundary (truncated BPTT; SAVN's pending updates
        become constants for the rest of their episode)."""
        self.h, self.c = self.h.detach(), self.c.detach()
        self.goal_table = None
        self.chain = Chain()
        if self.savn:
            self.deltas.detach()
            self.ring = deque((_Entered(e.features, e.prev, e.drop, e.h.detach(), e.c.detach())
                               for e in self.ring), maxlen=self.ring.maxlen)
            self.recorded.clear()  # their graph is gone: a window across the cut replays

    def snapshot(self) -> dict[str, torch.Tensor]:
        """The state entering a rollout (detached), for a replay (`restore`); not SAVN's."""
        snap = {"h": self.h.detach().clone(), "c": self.c.detach().clone(),
                "prev": self.prev.clone()}
        if self.foresi:
            snap.update(subgoal=self.subgoal.clone(), s0=self.s0.clone(), g=self.g.clone(),
                        age=self.age.clone())
        return snap

    def restore(self, snap: dict[str, torch.Tensor], rows: torch.Tensor) -> None:
        """Take the rows `rows` of a `snapshot` (this agent has len(rows) envs)."""
        if self.savn:
            raise NotImplementedError("SAVN's inner-step state is not replayed")
        for key, value in snap.items():
            setattr(self, key, value[rows].clone())
        self.chain = Chain()  # the restored state starts a recurrence

    # ---- one step -----------------------------------------------------------------------
    def step(self, features: torch.Tensor, target: torch.Tensor, starts: torch.Tensor,
             noise: torch.Tensor | None = None, drop: torch.Tensor | None = None,
             subgoal: torch.Tensor | None = None):
        """The state, action logits and dropout mask after this observation: (h [n, 512],
        logits [n, 6], mask). `starts` marks the envs whose observation begins an
        episode; `noise` (standard normal [n, `noise_width`]) is ForeSI's η (and a random
        sub-goal's draw) for those rows (None: drawn from torch's RNG); `drop` a dropout
        mask and `subgoal` ForeSI's sub-goals to reuse (a replay of a rollout; None: drawn
        when training, imagined)."""
        m = self.model
        self.target = target
        if bool(starts.any()):
            self._reset(starts)
        if drop is None and self.dropout > 0:
            keep = 1.0 - self.dropout
            drop = torch.bernoulli(torch.full((self.n, 256), keep, device=self.device)) / keep
        goal = None  # SAVN's per-env weights, or a chained step: the model makes it
        record = (self.savn and self.train and self.recorded_share <= 1
                  and torch.is_grad_enabled())
        if self.savn:
            self.ring.append(_Entered(features, self.prev, drop, self.h, self.c))
            self.deltas.recording = {} if record else None
        elif not self.chain.active(features):
            if self.goal_table is None:
                self.goal_table = m.goal_table()
            goal = self.goal_table[target]
        self.h, self.c = m.step(features, target, self.prev, self.h, self.c, goal,
                                self.deltas, drop, None if self.savn else self.chain)
        if subgoal is not None:
            self.subgoal = subgoal
        elif self.foresi:
            due = self.imagines(starts)
            if bool(due.any()):
                self._imagine(due, starts, target, noise)
        if self.foresi:
            self.age = self.age + 1
        logits = m.logits(self.h, self.subgoal, self.deltas)
        if self.savn:
            maps, self.deltas.recording = self.deltas.recording, None
            self.recorded.append(_Recorded(maps, self.h, logits) if record else None)
        return self.h, logits, drop

    @torch.no_grad()
    def peek(self, features: torch.Tensor, prev: torch.Tensor,
             rows: torch.Tensor | None = None) -> torch.Tensor:
        """h after one more observation of the envs `rows` (all: None) from their current
        state, without changing it (a value bootstrap's state)."""
        m = self.model
        if rows is None:
            rows = torch.arange(self.n, device=self.device)
        ctx = None if self.deltas is None else self.deltas.rows(rows)
        h, _ = m.step(features, self.target[rows], prev[rows], self.h[rows], self.c[rows],
                      None, ctx, None)
        return h

    def _reset(self, starts: torch.Tensor) -> None:
        keep = (~starts).to(self.h.dtype).unsqueeze(1)
        self.h, self.c = self.h * keep, self.c * keep
        self.prev = torch.where(starts, torch.full_like(self.prev, NO_ACTION), self.prev)
        if self.foresi:
            self.age = self.age.masked_fill(starts, 0)
        if self.savn:
            self.deltas.reset(starts)
            self.since = self.since.masked_fill(starts, 0)
            self.inner = self.inner.masked_fill(starts, 0)

    def imagines(self, starts: torch.Tensor) -> torch.Tensor:
        """ForeSI: the envs that imagine a sub-goal at the coming `step`, given its
        `starts`: those starting an episode and, with an interval (Ours-INT), those whose
        observation is step k·interval of their episode."""
        if not self.interval:
            return starts
        return starts | (self.age % self.interval == 0)

    def _imagine(self, due, starts, target, noise) -> None:
        """ForeSI: I = f_w([s_t : g]) + η for the envs `due`, s_t the state of this step
        (eq 5.6; s_0 for those starting an episode)."""
        m, rows = self.model, due.nonzero().squeeze(1)
        s = self.h[rows].detach()
        with torch.no_grad():
            g = m.word_vectors(target[rows])
        z = (torch.randn(len(rows), self.noise_width, device=self.device) if noise is None
             else noise[rows])
        eta = z[:, :s.shape[1]]
        if m.subgoal_rule == "random":  # table 5.3's Ours-RND: in f_w's place
            sub = perturb(random_subgoal(z[:, s.shape[1]:].to(self.device)), self.sigma2,
                          noise=eta)
        else:
            sub = imagine(m.generator, s, g, self.sigma2, noise=eta)
        dt = self.subgoal.dtype
        self.subgoal = self.subgoal.index_copy(0, rows, sub.to(dt))
        first = starts[rows]
        self.s0 = self.s0.index_copy(0, rows[first], s[first].to(dt))
        self.g = self.g.index_copy(0, rows[first], g[first].to(dt))

    @property
    def noise_width(self) -> int:
        """ForeSI: standard normals a new episode draws, η's (512) and, for a random
        sub-goal, its own after them (`step`'s `noise`)."""
        return self.h.shape[1] * (2 if self.model.subgoal_rule == "random" else 1)

    def acted(self, actions: torch.Tensor, done: torch.Tensor) -> None:
        """Record the actions taken; SAVN's due envs (not at their episode's end) take an
        inner step."""
        self.prev = actions
        if not self.savn:
            return
        self.since = self.since + 1
        due = (self.since == self.hp.savn_interval) & (self.inner < self.hp.savn_steps) & ~done
        if bool(due.any()):
            self._inner_step(due.nonzero().squeeze(1))

    def _inner_step(self, rows: torch.Tensor) -> None:
        m, hp = self.model, self.hp
        steps = list(self.recorded)
        recorded = len(steps) == hp.savn_interval and None not in steps
        # the recorded steps' gradient runs over every env, a replay's over the due ones
        if self.train and recorded and len(rows) >= self.recorded_share * self.n:
            hs = torch.stack([s.h.index_select(0, rows) for s in steps], 1)
            ps = torch.stack([F.softmax(s.logits.index_select(0, rows), dim=1) for s in steps], 1)
            with torch.enable_grad():
                loss = m.learned_loss(hs, ps).sum()
                pairs = {k: [p for s in steps for p in s.maps.get(k, ())] for k in steps[0].maps}
                new = self.deltas.update(loss, hp.savn_lr, True, pairs, rows)
            self._written(rows, new)
            return
        self.replays += 1
        sub = self.deltas.rows(rows)
        sub.recording = {}
        first = self.ring[0]
        h, c = first.h[rows], first.c[rows]
        if not self.train:
            h, c = h.detach(), c.detach()
        subgoal = None if self.subgoal is None else self.subgoal[rows]
        hs, ps = [], []
        with torch.enable_grad():
            for e in self.ring:
                h, c = m.step(e.features[rows], self.target[rows], e.prev[rows], h, c, None,
                              sub, None if e.drop is None else e.drop[rows])
                hs.append(h)
                ps.append(F.softmax(m.logits(h, subgoal, sub), dim=1))
            loss = m.learned_loss(torch.stack(hs, 1), torch.stack(ps, 1)).sum()
            new = sub.update(loss, hp.savn_lr, create_graph=self.train)
        self._written(rows, new)

    def _written(self, rows: torch.Tensor, new: dict) -> None:
        self.deltas.write(rows, self.inner[rows], new)
        self.inner = self.inner.index_add(0, rows, torch.ones_like(rows))
        self.since = self.since.index_fill(0, rows, 0)
