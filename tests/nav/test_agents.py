"""The navigation agents: every method end to end on a tiny cached world, the batched
acting path against one env at a time, the parts that make each method what it is, the
loss, resume, determinism and CLI errors."""

import contextlib
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from torch.func import functional_call

from algos.checkpoint import load_checkpoint
from algos.nav.acting import Agent
from algos.nav.collect import EpisodeHistory, collect
from algos.nav.config import A3CParams, NavEvalConfig, NavTrainConfig, parse_budget
from algos.nav.eval import load_run_model
from algos.nav.foresi import select_subgoal
from algos.nav.losses import a2c_loss, gae, rollout_tensors
from algos.nav.model import CRITIC_PREFIXES, METHODS, NO_ACTION, NavNet, build_model, load_prior
from algos.nav.savn import adapted_names, inner_step
from algos.nav.train import train
from algos.nav.vecenv import EpisodeEnd
from navsim.catalog import TARGETS

RES = 32  # the resolution of the `world` cache (tests/nav/conftest.py)


def tiny(world, method, **kw) -> NavTrainConfig:
    options = dict(method=method, budget="24episodes", workers=0, envs=4, rollout=8,
                   rooms=("bathroom",), scenes=(1,), val_scenes=(21,), val_every=12,
                   val_episodes=2, log_every=6, checkpoint_every=12, resolution=RES,
                   cache_dir=world["cache"], prior=world["prior"])
    return NavTrainConfig(**{**options, **kw})


@contextlib.contextmanager
def default_dtype(dtype):
    old = torch.get_default_dtype()
    torch.set_default_dtype(dtype)
    try:
        yield
    finally:
        torch.set_default_dtype(old)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_trains_checkpoints_and_evaluates(world, tmp_path, method):
    run = train(tiny(world, method), tmp_path / method)
    assert run.status == "complete"
    prog = pd.read_csv(tmp_path / method / "progress.csv")
    done = run.meta["episodes"]
    # a row every 6 episodes, validation every 12; the last update may pass the budget
    assert done >= 24 and list(prog.episodes) == list(range(6, done + 1, 6))
    assert (prog.frames.diff().dropna() >= 0).all() and prog.frames.iloc[-1] <= run.meta["frames"]
    assert list(prog.episodes[prog.val_sr.notna()]) == list(range(12, done + 1, 12))
    payload = load_checkpoint(tmp_path / method / "checkpoints" / "latest.pt")
    assert payload["counters"]["episodes"] == done
    if method != "random":
        losses = prog[["policy_loss", "value_loss", "entropy", "grad_norm"]].dropna()
        assert len(losses) and np.isfinite(losses.to_numpy()).all()
        # the updates moved every part the loss reaches (the policy, and the critic's head)
        init = build_model(method, world["prior"], 0,
                           tuple(payload["feature_shape"])).state_dict()
        moved = {k for k, v in payload["model"].items() if not torch.equal(v, init[k])}
        assert {"actor.weight", "lstm.weight_ih"} <= moved
        assert ("attention.q.weight" if "foresi" in method else "critic.weight") in moved
        # SAVN takes inner steps in its episodes; nothing else does
        assert (prog.inner_steps.max() > 0) == ("savn" in method)
    for name in ("latest", "best"):
        assert (tmp_path / method / "checkpoints" / f"{name}.pt").is_file()
    # checkpoint round trip: the evaluation model is the trained one
    model, cfg, _ = load_run_model(tmp_path / method, "latest")
    if method == "random":
        assert model is None
    else:
        for k, v in model.state_dict().items():
            assert torch.equal(v, payload["model"][k]), k
    from algos.nav.eval import evaluate

    ev = evaluate(tmp_path / method, NavEvalConfig(split="test", episodes=3, scenes=(26,)))
    df = ev.read_table("episodes.csv")
    assert len(df) == 3 and set(df.room_type) == {"bathroom"} and list(df.episode) == [0, 1, 2]
    assert {"episode", "room_type", "scene", "target", "success", "steps", "shortest_path",
            "spl", "return"} <= set(df.columns)
    assert (df.scene == 26).all() and ev.config["method"] == method


# ---- the batched acting path ----------------------------------------------------------
def _inputs(T, n, shape, seed=0):
    g = torch.Generator().manual_seed(seed)
    feats = torch.randn(T, n, *shape, generator=g)
    targets = torch.tensor([3, 7, 11, 20][:n])
    actions = torch.randint(0, 5, (T, n), generator=g)
    starts = torch.zeros(T, n, dtype=torch.bool)
    starts[0] = True
    starts[9, 1] = starts[4, 2] = True  # new episodes in the middle, at different steps
    noise = torch.randn(T, n, 512, generator=g)
    return feats, targets, actions, starts, noise


def _play(agent, feats, targets, actions, starts, noise, rows):
    hs, logits = [], []
    for t in range(len(feats)):
        h, lg, _ = agent.step(feats[t, rows], targets[rows], starts[t, rows], noise[t, rows])
        hs.append(h)
        logits.append(lg)
        agent.acted(actions[t, rows], torch.zeros(len(rows), dtype=torch.bool))
    return torch.stack(hs), torch.stack(logits)


@pytest.mark.parametrize("method, shape", [("a3c", (512,)), ("a3c-graph", (512,)),
                                           ("gve", (16, 3, 3)), ("foresi", (512,)),
                                           ("savn", (16, 3, 3)), ("savn-foresi", (512,))])
def test_batched_forward_equals_per_env_stepping(world, method, shape):
    """n envs in one forward give every env the hidden states and logits it gets alone,
    with episodes restarting at different steps (float64: equal to 1e-12)."""
    with default_dtype(torch.float64):
        torch.manual_seed(0)
        prior = load_prior(world["prior"])
        model = NavNet(method, prior, shape).double()  # buffers too
        hp = A3CParams(savn_lr=0.5)  # large enough that SAVN's inner steps change the policy
        data = _inputs(14, 3, shape)
        with torch.no_grad():
            H, L = _play(Agent(model, 3, hp, train=False), *data, torch.arange(3))
            for e in range(3):
                h, lg = _play(Agent(model, 1, hp, train=False), *data, torch.tensor([e]))
                torch.testing.assert_close(H[:, e], h[:, 0], rtol=0, atol=1e-12)
                torch.testing.assert_close(L[:, e], lg[:, 0], rtol=0, atol=1e-12)


def test_vec_env_equals_separate_envs_and_keeps_what_it_returned(world):
    """n slots step as n separately seeded envs would, resets included, and an observation
    taken at one step does not change at later steps (the rollout keeps them)."""
    from algos.nav.vecenv import VecNavEnv
    from navsim.env import NavConfig, ObjectNavEnv

    options = tiny(world, "a3c").env_options("train")
    vec = VecNavEnv(options, 3, [5, 6, 7])
    solo = [ObjectNavEnv(NavConfig(**options)) for _ in range(3)]
    obs = [env.reset(seed=s)[0] for env, s in zip(solo, [5, 6, 7], strict=True)]
    rng = np.random.default_rng(0)
    kept, expected, ends = [], [], 0
    for _ in range(40):
        kept.append(vec.features)
        expected.append(np.stack([o["features"] for o in obs]))
        assert list(vec.targets) == [o["target"] for o in obs]
        actions = rng.integers(6, size=3)
        _, done, ended = vec.step(actions)
        for i, env in enumerate(solo):
            obs[i], r, term, trunc, info = env.step(int(actions[i]))
            assert done[i] == (term or trunc)
            if term or trunc:
                e = next(x for x in ended if x.env == i)
                assert e.info["success"] == info["success"] and e.steps == info["steps"]
                obs[i] = env.reset()[0]
                ends += 1
    for k, x in zip(kept, expected, strict=True):
        np.testing.assert_array_equal(k, x)
    assert ends >= 3


def test_ppo_replays_the_rollout_exactly(world):
    """PPO's minibatch replay from the rollout's entering state gives the acting logits
    (ratio 1 before the first step), ForeSI's sub-goals and a mid-rollout reset included."""
    from algos.nav.ppo import ppo_steps, replay
    from algos.nav.train import Learner, RankActor, RankSpec

    for method in ("a3c", "foresi"):
        cfg = tiny(world, method, algorithm="ppo", envs=5, rollout=12, val_every=0)
        learner = Learner(cfg)
        actor = RankActor(RankSpec(cfg, 0, 0), learner.model)
        for _ in range(2):
            actor.agent.detach()
            start = actor.agent.snapshot()
            snap = actor.history.snapshot() if actor.history is not None else None
            with torch.no_grad():
                ro = collect(actor.agent, actor.vec, 12, actor.rng, actor.history)
                rows = torch.tensor([0, 3, 4])
                sub = replay(learner.model, ro, start, rows, cfg.hp)
            assert any(bool(s[rows].any()) for s in ro.starts[1:])  # an episode restarted
            torch.testing.assert_close(torch.stack(sub.logits), torch.stack(ro.logits)[:, rows],
                                       rtol=0, atol=1e-5)
        # exactly epochs x minibatches steps, the count learner processes wait on: 5 envs in
        # 4 minibatches are 2, 1, 1, 1 envs (chunking would give 3 minibatches)
        steps = list(ppo_steps(learner.model, ro, start, snap, cfg,
                               torch.Generator().manual_seed(0)))
        assert len(steps) == actor.steps_per_rollout() == cfg.ppo_epochs * 4
        actor.close()
    with pytest.raises(ValueError, match="ppo minibatches \\(4\\) cannot exceed the envs \\(3\\)"):
        tiny(world, "a3c", algorithm="ppo", envs=3)


def _reference_savn(model, hp, data, e, train):
    """SAVN of one env on dense parameters: `functional_call` on θ, θ' = θ − α∇ L_Adapt
    (`inner_step` on every parameter outside CRITIC_PREFIXES), as the thesis writes it."""
    feats, targets, actions, starts, _ = data
    adapted = adapted_names(model, CRITIC_PREFIXES)
    out, params, h, c = [], None, None, None
    for t in range(len(feats)):
        if starts[t, e]:
            params, (h, c) = dict(model.named_parameters()), model.initial_state(1)
            since = inner = 0
            prev, hs, ps = torch.tensor([NO_ACTION]), [], []
        h, c = functional_call(model, params, (feats[t, e:e + 1], targets[e:e + 1], prev, h, c),
                               {"part": "step"})
        lg = functional_call(model, params, (h,), {"part": "logits"})
        out.append(lg[0])
        hs.append(h)
        ps.append(torch.softmax(lg, 1))
        prev, since = actions[t, e:e + 1], since + 1
        if since == hp.savn_interval and inner < hp.savn_steps:
            loss = model.learned_loss(torch.cat(hs[-since:]), torch.cat(ps[-since:]))
            params = inner_step(loss, params, adapted, hp.savn_lr, create_graph=train)
            if not train:  # first order at test time
                params = {k: v.detach().requires_grad_() for k, v in params.items()}
                h, c = h.detach(), c.detach()
            inner, since = inner + 1, 0
    return torch.stack(out)


@pytest.mark.parametrize("record", [True, False])
def test_savn_batched_adaptation_equals_the_one_env_dense_path(world, record):
    """The production SAVN path (`Agent`: per-env low-rank updates of the maps of the
    production exclusion) against one env at a time on dense parameters: the same logits
    at test time (first order), and in training the same gradient of a loss on the logits
    for every parameter, the learned loss's included (second order), float64; in training
    with the windows the acting steps recorded and with every window replayed."""
    with default_dtype(torch.float64):
        torch.manual_seed(0)
        model = NavNet("savn", None, (8, 3, 3))
        hp = A3CParams(savn_lr=0.5)
        data = _inputs(20, 3, (8, 3, 3))
        # every parameter the dense inner step adapts is a map the batched path adapts
        maps = model.adapted_maps()
        covered = {w for w, _, _, _ in maps.values()} | {b for _, b, _, _ in maps.values() if b}
        assert covered == set(adapted_names(model, CRITIC_PREFIXES))
        with torch.no_grad():
            _, L = _play(Agent(model, 3, hp, train=False), *data, torch.arange(3))
        for e in range(3):
            ref = _reference_savn(model, hp, data, e, train=False).detach()
            torch.testing.assert_close(L[:, e], ref, rtol=0, atol=1e-12)
        plain = _play(Agent(model, 3, A3CParams(savn_steps=0), train=False), *data,
                      torch.arange(3))[1]
        assert (L - plain).abs().max() > 1e-5  # the inner steps changed the policy
        w = torch.randn(20, 3, 6)
        model.zero_grad()
        agent = Agent(model, 3, hp, train=True, recorded_share=0 if record else math.inf)
        (_play(agent, *data, torch.arange(3))[1] * w).sum().backward()
        # six inner-step calls (t = 5, 9, 11, 14, 15, 17), none across a cut
        assert agent.replays == (0 if record else 6)
        batched = {k: p.grad.clone() for k, p in model.named_parameters() if p.grad is not None}
        model.zero_grad()
        sum((_reference_savn(model, hp, data, e, True) * w[:, e]).sum()
            for e in range(3)).backward()
        dense = {k: p.grad.clone() for k, p in model.named_parameters() if p.grad is not None}
        assert set(batched) == set(dense) and "learned_loss.convs.0.weight" in dense
        for k in dense:
            torch.testing.assert_close(batched[k], dense[k], rtol=1e-9, atol=1e-12, msg=k)


def test_savn_recorded_windows_equal_replays_across_a_rollout_cut():
    """A truncated-BPTT cut (`detach`) inside SAVN windows: the windows it splits are
    replayed, the later ones taken from the acting steps; the logits and the second-order
    gradient of a loss on them equal those of replaying every window (float64)."""
    with default_dtype(torch.float64):
        torch.manual_seed(1)
        model = NavNet("savn", None, (8, 3, 3))
        hp = A3CParams(savn_lr=0.5)
        feats, targets, actions, starts, noise = _inputs(20, 3, (8, 3, 3), seed=3)
        w = torch.randn(20, 3, 6)
        out = {}
        for record in (True, False):
            agent = Agent(model, 3, hp, train=True, recorded_share=0 if record else math.inf)
            model.zero_grad()
            logits = []
            for t in range(20):
                if t == 8:  # env 0's window 6-11 and env 2's 4-9 span the cut
                    agent.detach()
                logits.append(agent.step(feats[t], targets, starts[t], noise[t])[1])
                agent.acted(actions[t], torch.zeros(3, dtype=torch.bool))
            L = torch.stack(logits)
            (L * w).sum().backward()
            out[record] = (L.detach(), agent.replays,
                           {k: p.grad.clone() for k, p in model.named_parameters()
                            if p.grad is not None})
        (l1, replays1, g1), (l0, replays0, g0) = out[True], out[False]
        torch.testing.assert_close(l1, l0, rtol=0, atol=1e-12)
        assert set(g1) == set(g0) and "learned_loss.convs.0.weight" in g1
        for k in g0:
            torch.testing.assert_close(g1[k], g0[k], rtol=1e-9, atol=1e-12, msg=k)
        assert (replays1, replays0) == (2, 6)


def test_savn_trains_under_bf16_autocast():
    """SAVN's rollout and second-order backward under bfloat16 autocast (`--precision
    bf16`): the gradient points where the float32 one does."""
    torch.manual_seed(0)
    model = NavNet("savn", None, (8, 3, 3))
    hp = A3CParams(savn_lr=0.5)
    data = _inputs(14, 3, (8, 3, 3))
    w = torch.randn(14, 3, 6)
    grads = []
    for bf16 in (False, True):
        model.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            L = _play(Agent(model, 3, hp, train=True), *data, torch.arange(3))[1]
        (L.float() * w).sum().backward()
        grads.append(torch.cat([p.grad.flatten() for p in model.parameters()
                                if p.grad is not None]))
    assert grads[1].dtype == torch.float32 and len(grads[0]) == len(grads[1])
    assert torch.nn.functional.cosine_similarity(grads[0], grads[1], dim=0) > 0.99


def test_savn_row_products_keep_second_order_gradients_under_autocast():
    """`savn._RowTimes` (the per-env products of `Deltas`) against autograd's batched
    product under bfloat16 autocast: the first and the second derivatives (a gradient of
    a gradient, as SAVN's outer step takes) agree, none of them lost to a cast."""
    from algos.nav.savn import _RowTimes

    g = torch.Generator().manual_seed(0)
    v0, M0 = torch.randn(4, 5, generator=g), torch.randn(4, 5, 7, generator=g)
    w = torch.randn(4, 7, generator=g)
    out = []
    for fn in (_RowTimes.apply, lambda v, M: torch.bmm(v.unsqueeze(1), M).squeeze(1)):
        v, M = v0.clone().requires_grad_(), M0.clone().requires_grad_()
        with torch.autocast("cpu", dtype=torch.bfloat16):
            y = fn(torch.tanh(v), M * 1.5)
            gv, gm = torch.autograd.grad((y.float() * w).sum(), [v, M], create_graph=True)
            second = torch.autograd.grad((gv.float() ** 2).sum() + (gm.float() ** 3).sum(),
                                         [v, M])
        out.append([y, gv, gm, *second])
    for a, b in zip(*out, strict=True):
        assert a.dtype == b.dtype
        torch.testing.assert_close(a.float(), b.float(), rtol=0.02, atol=0.02)


def test_method_parts_act_where_they_belong(world):
    """GVE's graph feeds the critic only; the scene-prior GCN feeds the LSTM; ForeSI's actor
    reads the imagined sub-goal; a missing prior is refused."""
    torch.manual_seed(0)
    prior = load_prior(world["prior"])
    f, target = torch.randn(4, 512), torch.tensor([3, 4, 5, 6])
    h, c = torch.randn(4, 512), torch.randn(4, 512)
    prev = torch.tensor([0, 1, 2, NO_ACTION])
    gve = NavNet("gve", prior)
    h1, _ = gve.step(f, target, prev, h, c)
    v1, lg1 = gve.values(h1, f), gve.logits(h1)
    with torch.no_grad():
        for p in gve.gve.parameters():
            p.add_(0.5)
    h2, _ = gve.step(f, target, prev, h, c)
    assert torch.equal(h1, h2) and torch.equal(lg1, gve.logits(h2))  # the policy ignores it
    assert (gve.values(h2, f) - v1).abs().min() > 1e-4  # the critic reads it
    graph = NavNet("a3c-graph", prior)
    g1, _ = graph.step(f, target, prev, h, c)
    graph.graph.graph.copy_(torch.eye(graph.graph.n))  # a prior without edges
    g2, _ = graph.step(f, target, prev, h, c)
    assert (g1 - g2).abs().max() > 1e-5  # the prior graph is part of the LSTM input
    foresi = NavNet("foresi")
    s1, s2 = torch.zeros(4, 512), torch.randn(4, 512)
    assert (foresi.logits(h, s1) - foresi.logits(h, s2)).abs().max() > 1e-4
    with pytest.raises(ValueError, match="needs the prior"):
        NavNet("gve", None)
    with pytest.raises(ValueError, match="vector"):
        NavNet("a3c", None, (4, 4))


# ---- rollouts, values and the loss ----------------------------------------------------
class Corridor:
    """n corridors with the `VecNavEnv` interface: MoveAhead (0) advances, Stop (5) at the
    end succeeds (+5), every other step costs 0.01; the step limit truncates. Features
    encode the position, so actions decide everything."""

    def __init__(self, n, length=3, max_steps=6, dim=8):
        self.n, self.length, self.max_steps, self.dim = n, length, max_steps, dim
        self.pos = np.zeros(n, int)
        self.t = np.zeros(n, int)
        self.ret = np.zeros(n)
        self.first = np.ones(n, bool)
        self.targets = np.full(n, 3)
        self.features = np.zeros((n, dim), np.float32)
        self._observe()

    def _observe(self):
        self.features[:] = 0
        self.features[np.arange(self.n), self.pos] = 1

    def step(self, actions):
        rewards, done, ended = np.zeros(self.n, np.float32), np.zeros(self.n, bool), []
        self.first[:] = False
        for i, a in enumerate(actions):
            self.t[i] += 1
            stop, success = a == 5, a == 5 and self.pos[i] == self.length
            rewards[i] = 5.0 if success else -0.01
            self.ret[i] += rewards[i]
            if not stop:
                self.pos[i] = min(self.pos[i] + (a == 0), self.length)
            if stop or self.t[i] >= self.max_steps:
                done[i] = True
                final = None
                if not stop:
                    final = np.zeros(self.dim, np.float32)
                    final[self.pos[i]] = 1
                info = {"success": bool(success), "shortest_path": self.length + 1,
                        "room_type": "bathroom", "scene": 1, "target": "sink"}
                ended.append(EpisodeEnd(i, info, int(self.t[i]), float(self.ret[i]),
                                        not stop, final))
                self.pos[i], self.t[i], self.ret[i], self.first[i] = 0, 0, 0.0, True
        self._observe()
        return rewards, done, ended


def _scripted(monkeypatch, plan):
    """Make `collect` take the actions plan[(t, env)] (default MoveAhead)."""
    from algos.nav import collect as module

    clock = {"t": 0}

    def sample(logits, u):
        t = clock["t"]
        clock["t"] += 1
        return torch.tensor([plan.get((t, e), 0) for e in range(len(logits))])

    monkeypatch.setattr(module, "sample", sample)


def test_gae_and_the_loss_match_the_a3c_episode_loss(monkeypatch):
    """Over a rollout with an episode ended by Stop, one truncated and bootstrapped from V
    of its last state, and ones cut by the rollout's end: advantages and returns equal
    A3C's per-episode recursion, and the loss is its sum per env, averaged over envs."""
    torch.manual_seed(1)
    model = NavNet("a3c", None, (8,))
    hp = A3CParams(gamma=0.9, tau=0.7)
    # env 0: Stop at step 3 (success), then MoveAhead; env 1: truncated at 6 steps
    _scripted(monkeypatch, {(3, 0): 5})
    vec = Corridor(2, length=3, max_steps=6)
    agent = Agent(model, 2, hp, train=True)
    ro = collect(agent, vec, 8, torch.Generator())
    loss, logs, vals = a2c_loss(model, ro, hp)
    rewards, done, trunc = rollout_tensors(ro, "cpu")
    assert [int(e.end.env) for e in ro.ended] == [0, 1] and bool(trunc[5, 1]) and bool(done[3, 0])
    adv, ret = gae(rewards, vals.v, done, trunc, vals.trunc, vals.end, hp.gamma, hp.tau)
    v = vals.v.detach()
    for e in range(2):  # A3C's recursion, one episode at a time
        ends = [t for t in range(8) if done[t, e]]
        for a, b in zip([0] + [t + 1 for t in ends], ends + [7], strict=True):
            last_done = b in ends
            boot = 0.0 if last_done and not trunc[b, e] else float(
                vals.trunc[b, e] if last_done else vals.end[e])
            R, g = boot, 0.0
            for t in range(b, a - 1, -1):
                R = float(rewards[t, e]) + hp.gamma * R
                nv = boot if t == b else float(v[t + 1, e])
                g = g * hp.gamma * hp.tau + float(rewards[t, e]) + hp.gamma * nv - float(v[t, e])
                assert ret[t, e].item() == pytest.approx(R, abs=1e-5)
                assert adv[t, e].item() == pytest.approx(g, abs=1e-5)
    logp_all = torch.log_softmax(torch.stack(ro.logits), 2)
    ent = -(logp_all.exp() * logp_all).sum(2)
    logp = logp_all.gather(2, torch.stack(ro.actions)[..., None])[..., 0]
    by_hand = (-(logp * adv).sum() - hp.entropy * ent.sum()
               + hp.value_coef * 0.5 * ((ret - vals.v) ** 2).sum()) / 2
    torch.testing.assert_close(loss, by_hand)
    assert logs["entropy"] == pytest.approx(ent.mean().item())


def test_chained_training_steps_give_the_plain_cells_gradients_over_rollouts(monkeypatch):
    """The production path (`Agent` in training: chained LSTM steps, episode resets, the
    truncated-BPTT cut between rollouts) against the same rollouts through the plain
    cell: the same states, and the same loss gradient of every parameter per rollout."""
    from algos.nav.lstm_chain import Chain

    def run(chained):
        torch.manual_seed(3)
        model = NavNet("a3c", None, (8,))
        hp = A3CParams()
        # episodes of 3-6 steps: resets fall inside both rollouts
        _scripted(monkeypatch, {(t, e): 5 for t in range(16) for e in range(3)
                                if (t + e) % 4 == 3})
        monkeypatch.setattr(Chain, "active", staticmethod(lambda x: chained))
        agent, vec = Agent(model, 3, hp, train=True), Corridor(3, length=3, max_steps=6)
        out = []
        for _ in range(2):
            agent.detach()
            model.zero_grad(set_to_none=True)
            ro = collect(agent, vec, 8, torch.Generator())
            a2c_loss(model, ro, hp)[0].backward()
            out.append(({k: p.grad.clone() for k, p in model.named_parameters()
                         if p.grad is not None}, torch.stack(ro.hidden).detach()))
        return out, agent.chain

    plain, _ = run(False)
    chained, chain = run(True)
    assert len(chain.inputs) == 8  # the second rollout's steps were chained
    for (g_plain, h_plain), (g_chain, h_chain) in zip(plain, chained, strict=True):
        torch.testing.assert_close(h_chain, h_plain)
        assert set(g_chain) == set(g_plain) and "lstm.weight_hh" in g_plain
        for k, g in g_plain.items():
            torch.testing.assert_close(g_chain[k], g, rtol=1e-4, atol=1e-5, msg=k)


def test_foresi_values_across_rollouts_and_subgoals_of_successes(monkeypatch):
    """ForeSI's batched critic over [history from earlier rollouts, rollout] equals the
    critic of each whole episode on its own (eqs 5.3-5.4), and a successful episode's
    sub-goal is its state of maximal attention at its last step (Algorithm 1)."""
    torch.manual_seed(2)
    model = NavNet("foresi", None, (8,))
    hp = A3CParams()
    _scripted(monkeypatch, {(t, 0): 5 for t in (6, 11)})  # env 0 stops at its end twice
    vec = Corridor(2, length=3, max_steps=7)
    agent = Agent(model, 2, hp, train=True)
    history = EpisodeHistory(2, 8, 512, "cpu")
    hidden, values = [[], []], [[], []]  # per env: every state and its batched value
    checked = {"episodes": 0, "successes": 0}
    for _ in range(3):  # rollouts of 4: episodes cross their boundaries
        agent.detach()
        snap = history.snapshot()
        ro = collect(agent, vec, 4, torch.Generator(), history)
        vals = a2c_loss(model, ro, hp, snap)[2]
        for t in range(4):
            for e in range(2):
                if ro.starts[t][e]:
                    hidden[e].append([])
                    values[e].append([])
                hidden[e][-1].append(ro.hidden[t][e].detach())
                values[e][-1].append(vals.v[t, e].detach())
            for end in (x for x in ro.ended if x.t == t):
                e = end.end.env
                H = torch.stack(hidden[e][-1])
                v, alpha = model.attention.forward_all(H)
                torch.testing.assert_close(torch.stack(values[e][-1]), v.detach())
                checked["episodes"] += 1
                if end.end.info["success"]:
                    j = int(vals.alpha[e, t].argmax())
                    torch.testing.assert_close(vals.states[e, j], H[int(alpha[-1].argmax())])
                    # Ours-ATT's target: the batched sequence holds other episodes' states
                    # and padding, which must weigh nothing
                    torch.testing.assert_close(
                        select_subgoal(vals.states[e], vals.alpha[e, t], "attended"),
                        alpha[-1] @ H)
                    checked["successes"] += 1
    # env 0 succeeds twice; env 1 is truncated, its second episode crossing two rollouts
    assert checked == {"episodes": 3, "successes": 2}


def test_foresi_rnd_sees_a_random_subgoal_that_ignores_the_episode():
    """Table 5.3's Ours-RND has no f_w: a new episode's sub-goal is tanh(s), s ~ N(0, 0.5 I),
    plus eq 5.6's η; it is the same whatever the start and the target, and held for the
    episode. ForeSI's own sub-goal, from the same draws, depends on the target."""
    torch.manual_seed(0)
    rnd, foresi = NavNet("foresi-rnd", None, (8,)), NavNet("foresi", None, (8,))
    assert not hasattr(rnd, "generator") and hasattr(foresi, "generator")
    g = torch.Generator().manual_seed(1)
    z = torch.randn(1, 1024, generator=g).expand(2, 1024)  # both envs draw alike
    feats, targets = torch.randn(2, 8, generator=g), torch.tensor([3, 7])
    every, none = torch.ones(2, dtype=torch.bool), torch.zeros(2, dtype=torch.bool)
    subgoals = {}
    for name, model in (("rnd", rnd), ("foresi", foresi)):
        agent = Agent(model, 2, A3CParams(), train=True, sigma2=0.25)
        assert agent.noise_width == (1024 if name == "rnd" else 512)
        agent.step(feats, targets, every, z[:, :agent.noise_width])
        subgoals[name] = agent.subgoal.clone()
        if name == "rnd":
            # tanh of a normal of variance 0.5 (z = √2 gives tanh(1)), then η of σ² = 0.25
            torch.testing.assert_close(
                agent.subgoal, torch.tanh(math.sqrt(0.5) * z[:, 512:]) + 0.5 * z[:, :512])
            agent.step(feats.flip(0), targets, none, torch.randn(2, 1024, generator=g))
            torch.testing.assert_close(agent.subgoal, subgoals["rnd"])  # held
            agent.step(feats, targets, torch.tensor([False, True]),
                       torch.randn(2, 1024, generator=g))
            assert torch.equal(agent.subgoal[0], subgoals["rnd"][0])
            assert (agent.subgoal[1] - subgoals["rnd"][1]).abs().max() > 0.1  # a new draw
    torch.testing.assert_close(subgoals["rnd"][0], subgoals["rnd"][1])
    assert (subgoals["foresi"][0] - subgoals["foresi"][1]).abs().max() > 1e-3


def _successes_buffered(world, monkeypatch, method, **kw):
    """Three rollouts of 4 steps of one learner process on two corridors in which env 0
    succeeds twice (Stop at steps 6 and 11, episodes of 7 and 5 states): (model, env 0's
    two episodes' states (T, 512) each, the f_w tuples the rollouts' reports carried)."""
    from algos.nav import train as train_module

    torch.manual_seed(4)
    cfg = tiny(world, method, envs=2, rollout=4, **kw)
    model = NavNet(method, None, (8,))
    actor = train_module.RankActor(train_module.RankSpec(cfg, 0, 0), model)
    actor.vec = Corridor(2, length=3, max_steps=7)
    actor.history = EpisodeHistory(2, 8, 512, "cpu")
    _scripted(monkeypatch, {(t, 0): 5 for t in (6, 11)})
    hidden, subgoals = [[], []], []
    real_collect = train_module.collect

    def collect(*args, **kw):  # keep each env's states, as the episodes' truth
        ro = real_collect(*args, **kw)
        for t in range(ro.steps):
            for e in range(2):
                if ro.starts[t][e]:
                    hidden[e].append([])
                hidden[e][-1].append(ro.hidden[t][e].detach())
        return ro

    monkeypatch.setattr(train_module, "collect", collect)
    for _ in range(3):
        for report in actor.gradients():
            subgoals += report.subgoals
    return model, [torch.stack(h) for h in hidden[0][:2]], subgoals


def test_foresi_att_buffers_the_attended_average_of_each_success(world, monkeypatch):
    """Ours-ATT through the learner's own rollout: each success of a process's rollout
    reaches f_w's buffer as Σ_t α_t s_t over its episode's states, not as one of them
    (plain ForeSI's Algorithm 1 target)."""
    model, episodes, subgoals = _successes_buffered(world, monkeypatch, "foresi-att")
    assert len(subgoals) == 2
    for (s0, _, sub), H in zip(subgoals, episodes, strict=True):
        alpha = model.attention.forward_all(H)[1][-1].detach()
        torch.testing.assert_close(sub, alpha @ H)
        torch.testing.assert_close(s0, H[0])
        assert (H - sub).abs().amax(1).min() > 1e-3  # no single state of the episode


def test_foresi_int_imagines_every_interval_from_that_steps_state():
    """Table 5.3's Ours-INT: a sub-goal at each episode's steps 0, k, 2k, ..., each
    f_w([s_t : g]) + η from that step's state s_t, held in between; a new episode starts
    the count again. `imagines` names those envs before the step (evaluation draws their
    η from their own streams), and plain ForeSI imagines once per episode."""
    torch.manual_seed(3)
    model = NavNet("foresi-int", None, (8,))
    k = 3
    agent = Agent(model, 2, A3CParams(subgoal_interval=k), train=True, sigma2=0.25)
    plain = Agent(NavNet("foresi", None, (8,)), 2, A3CParams(subgoal_interval=k), train=True)
    assert agent.interval == k and plain.interval == 0
    g = torch.Generator().manual_seed(5)
    targets = torch.tensor([3, 7])
    # env 1 starts a new episode at step 4, so its sub-goals fall on steps 0, 3, 4 and 7
    starts = {0: [True, True], 4: [False, True]}
    expected_due = {0: [1, 1], 3: [1, 1], 4: [0, 1], 6: [1, 0], 7: [0, 1]}
    made, first = {0: [], 1: []}, {}
    for t in range(9):
        st = torch.tensor(starts.get(t, [False, False]))
        due = agent.imagines(st)
        assert due.tolist() == [bool(x) for x in expected_due.get(t, [0, 0])], t
        assert plain.imagines(st).tolist() == st.tolist()
        noise = torch.randn(2, 512, generator=g)
        before = agent.subgoal.clone()
        h, _, _ = agent.step(torch.randn(2, 8, generator=g), targets, st, noise)
        for e in range(2):
            if due[e]:
                with torch.no_grad():
                    want = model.generator(h[e:e + 1].detach(),
                                           model.word_vectors(targets[e:e + 1])) \
                        + 0.5 * noise[e:e + 1]
                torch.testing.assert_close(agent.subgoal[e:e + 1], want)
                made[e].append(t)
                if st[e]:
                    first[e] = h[e].detach().clone()
            else:
                assert torch.equal(agent.subgoal[e], before[e])
    assert made == {0: [0, 3, 6], 1: [0, 3, 4, 7]}
    # the buffer's s_0 and g stay the episode's first state and target: only a start
    # writes them, not the later sub-goals
    for e in range(2):
        torch.testing.assert_close(agent.s0[e], first[e])
    with torch.no_grad():
        torch.testing.assert_close(agent.g, model.word_vectors(targets))


def test_foresi_int_buffers_one_tuple_per_subgoal_with_the_attention_ahead(world, monkeypatch):
    """Ours-INT through the learner's own rollout: each success of a process's rollout
    gives f_w one tuple per sub-goal the episode imagined (steps 0, k, 2k, ...), each
    (s_t, g, s_t*) with t* the state of maximal final-step attention at or after t, over
    episodes that cross rollout boundaries."""
    k = 3
    model, episodes, subgoals = _successes_buffered(world, monkeypatch, "foresi-int",
                                                    hp=A3CParams(subgoal_interval=k))
    anchors = [(i, t) for i, H in enumerate(episodes) for t in range(0, len(H), k)]
    assert [len(H) for H in episodes] == [7, 5] and len(subgoals) == len(anchors) == 5
    ahead = []
    for (s, g, sub), (i, t) in zip(subgoals, anchors, strict=True):
        H = episodes[i]
        alpha = model.attention.forward_all(H)[1][-1].detach()
        star = t + int(alpha[t:].argmax())
        torch.testing.assert_close(s, H[t])
        torch.testing.assert_close(sub, H[star])
        torch.testing.assert_close(g, model.word_vectors(torch.tensor([3]))[0].detach())
        ahead.append(star)
    assert all(star >= t for star, (_, t) in zip(ahead, anchors, strict=True))



def test_f_w_trains_each_time_its_buffer_fills_and_keeps_every_tuple(world, monkeypatch):
    """Algorithm 1: M is trained on and emptied as soon as it holds M_max tuples, so an
    update that brings more than fits (ten tuples, M_max = 4) trains twice, on its first
    eight tuples in order, and keeps the last two for the next update; none is lost."""
    from algos.nav import train as train_module

    fitted = []

    def train_generator(gen, optimizer, batch, epochs):
        assert gen is learner.model.generator and optimizer is learner.generator_optimizer
        assert epochs == A3CParams().generator_epochs
        fitted.append(batch[2][:, 0].tolist())
        return float(len(fitted)), 0.1 * len(fitted)  # each fit its own losses

    monkeypatch.setattr(train_module, "train_generator", train_generator)
    learner = train_module.Learner(tiny(world, "foresi", hp=A3CParams(buffer_size=4)))

    def tuple_(k):  # (s_0, g, ŝ) with ŝ marked k
        return torch.zeros(512), torch.zeros(512), torch.full((512,), float(k))

    reports = [train_module.Report(0, subgoals=[tuple_(k) for k in range(6)]),
               train_module.Report(0, subgoals=[tuple_(k) for k in range(6, 10)])]
    logs = learner.step(reports)
    assert fitted == [[0, 1, 2, 3], [4, 5, 6, 7]]
    assert len(learner.buffer) == 2
    # the update logs the mean of its two fits' losses
    assert logs["generator_loss"] == pytest.approx(1.5)
    assert logs["generator_fit"] == pytest.approx(0.15)
    logs = learner.step([train_module.Report(0, subgoals=[tuple_(10), tuple_(11)])])
    assert fitted[-1] == [8, 9, 10, 11] and len(learner.buffer) == 0
    assert (logs["generator_loss"], logs["generator_fit"]) == pytest.approx((3, 0.3))
    logs = learner.step([train_module.Report(0, subgoals=[tuple_(12)])])
    assert "generator_loss" not in logs and len(learner.buffer) == 1  # no fit: nothing said


# ---- runs -------------------------------------------------------------------------------
def test_same_seed_same_progress_and_resume_continues(world, tmp_path):
    a = train(tiny(world, "a3c", val_every=0), tmp_path / "a")
    b = train(tiny(world, "a3c", val_every=0), tmp_path / "b")
    cols = ["episodes", "frames", "sr", "spl", "return", "policy_loss", "value_loss"]
    pa, pb = pd.read_csv(a.path / "progress.csv"), pd.read_csv(b.path / "progress.csv")
    pd.testing.assert_frame_equal(pa[cols], pb[cols])
    done = a.meta["episodes"]
    cfg = tiny(world, "a3c", val_every=0, budget=f"{done + 12}episodes")
    r = train(cfg, tmp_path / "a", resume=True)
    prog = pd.read_csv(r.path / "progress.csv")
    assert list(prog.episodes) == list(range(6, r.meta["episodes"] + 1, 6))
    assert r.meta["episodes"] >= done + 12
    meta = json.loads((r.path / "run.json").read_text())
    assert meta["status"] == "complete"
    # the run says which cache (and so which encoder) it trained on, and resume keeps it
    man = json.loads((Path(world["cache"]) / "manifest.json").read_text())
    assert man["settings"]["encoder"] not in (None, "none")
    assert meta["cache"] == {"fingerprint": man["fingerprint"],
                             "encoder": man["settings"]["encoder"]}
    assert load_checkpoint(r.path / "checkpoints" / "latest.pt")["counters"]["episodes"] == \
        r.meta["episodes"]


def test_foresi_rnd_without_a_generator_resumes(world, tmp_path):
    """Ours-RND has no f_w and no optimiser of its own: its checkpoint resumes (the
    policy's optimiser and counters restored, nothing of f_w asked for)."""
    a = train(tiny(world, "foresi-rnd", val_every=0), tmp_path / "a")
    done = a.meta["episodes"]
    first = load_checkpoint(tmp_path / "a" / "checkpoints" / "latest.pt")
    assert first["generator_optimizer"] is None
    assert not any(k.startswith("generator.") for k in first["model"])
    r = train(tiny(world, "foresi-rnd", val_every=0, budget=f"{done + 12}episodes"),
              tmp_path / "a", resume=True)
    assert r.status == "complete" and r.meta["episodes"] >= done + 12
    after = load_checkpoint(tmp_path / "a" / "checkpoints" / "latest.pt")
    assert after["counters"]["updates"] > first["counters"]["updates"]
    assert after["optimizer"]["state"][0]["step"] > first["optimizer"]["state"][0]["step"]


def test_resume_refuses_a_cache_rebuilt_since(world, tmp_path):
    """A run goes on only on the views it trained on: after the cache's manifest names
    another encoder (a rebuild), --resume is refused with one line, nothing rewritten."""
    import shutil

    from reports.records import RunDirError

    cache = tmp_path / "cache"
    shutil.copytree(world["cache"], cache)
    run = train(tiny(world, "a3c", val_every=0, budget="6episodes", cache_dir=str(cache)),
                tmp_path / "run")
    before = (run.path / "progress.csv").read_text()
    file = cache / "manifest.json"
    man = json.loads(file.read_text())
    man["settings"]["encoder"] = "0123456789abcdef"
    file.write_text(json.dumps(man))
    with pytest.raises(RunDirError, match="encoder .* the cache now has 0123456789abcdef"):
        train(tiny(world, "a3c", val_every=0, budget="12episodes", cache_dir=str(cache)),
              run.path, resume=True)
    # a rebuild under other settings (another renderer, say) changes the fingerprint
    man["settings"]["encoder"] = json.loads((Path(world["cache"]) / "manifest.json")
                                            .read_text())["settings"]["encoder"]
    man["fingerprint"] = "fedcba9876543210"
    file.write_text(json.dumps(man))
    with pytest.raises(RunDirError, match="fingerprint .* the cache now has fedcba9876543210"):
        train(tiny(world, "a3c", val_every=0, budget="12episodes", cache_dir=str(cache)),
              run.path, resume=True)
    assert (run.path / "progress.csv").read_text() == before


def test_the_model_reads_the_features_the_run_asks_for(world, tmp_path):
    """--features map gives the model the encoder's (C, H, W) map and pooled the 512-d view of
    it; run.json records the choice, evaluation serves the same view, resume refuses the
    other one, and a run.json from before the choice read the pooled vector."""
    import dataclasses

    from algos.nav.eval import evaluate
    from reports.records import RunDirError

    shapes = {}
    for view in ("map", "pooled"):
        run = train(tiny(world, "a3c", val_every=0, budget="6episodes", features=view),
                    tmp_path / view)
        assert json.loads((run.path / "run.json").read_text())["config"]["features"] == view
        model, cfg, _ = load_run_model(run.path, "latest")
        shapes[view] = model.feature_shape
        ev = evaluate(run.path, NavEvalConfig(split="test", episodes=2, scenes=(26,)))
        assert ev.config["env"]["features"] == view and len(ev.read_table("episodes.csv")) == 2
    assert shapes == {"map": (128, 4, 4), "pooled": (512,)}
    with pytest.raises(RunDirError, match="features 'map', not 'pooled'"):
        train(dataclasses.replace(tiny(world, "a3c", val_every=0, budget="12episodes"),
                                  features="pooled"), tmp_path / "map", resume=True)
    meta = json.loads((tmp_path / "pooled" / "run.json").read_text())
    del meta["config"]["features"]
    (tmp_path / "pooled" / "run.json").write_text(json.dumps(meta))
    assert load_run_model(tmp_path / "pooled", "latest")[1].features == "pooled"
    with pytest.raises(ValueError, match="unknown features 'cells'"):
        tiny(world, "a3c", features="cells")


def test_two_learner_processes_are_deterministic_and_average_their_gradients(world, tmp_path):
    """Two processes with 2 envs each: the same records for a seed, and not the records of
    one process with 2 envs (the second process's episodes count)."""
    kw = dict(val_every=0, workers=2, envs=2, budget="12episodes")
    a = train(tiny(world, "savn", **kw), tmp_path / "a")
    b = train(tiny(world, "savn", **kw), tmp_path / "b")
    cols = ["episodes", "frames", "sr", "return", "policy_loss", "value_loss", "grad_norm"]
    pa, pb = pd.read_csv(a.path / "progress.csv"), pd.read_csv(b.path / "progress.csv")
    pd.testing.assert_frame_equal(pa[cols], pb[cols])
    ca = load_checkpoint(a.path / "checkpoints" / "latest.pt")
    cb = load_checkpoint(b.path / "checkpoints" / "latest.pt")
    assert all(torch.equal(ca["model"][k], cb["model"][k]) for k in ca["model"])
    # per update, two processes see twice the frames of one (a3c: every env plays every
    # step; SAVN's aligned starts leave waiting steps out of the frames, see
    # test_savn_aligned_starts_wait_for_the_clock_and_adapt_together)
    two = train(tiny(world, "a3c", **kw), tmp_path / "two")
    one = train(tiny(world, "a3c", **{**kw, "workers": 0}), tmp_path / "one")
    per_update = [r.meta["frames"] / load_checkpoint(r.path / "checkpoints" / "latest.pt")[
        "counters"]["updates"] for r in (two, one)]
    assert per_update == [2 * 2 * 8, 2 * 8]  # processes x envs x rollout


def test_savn_aligned_starts_wait_for_the_clock_and_adapt_together(world):
    """SAVN's rollouts align episode starts to its inner-step interval k: an env whose
    episode ended waits, unplayed, until the agent's clock is a multiple of k, so every
    episode starts on such a step and all envs take their inner steps on the same steps, in
    one call. The rollout's frames are its played steps, and the loss does not read the
    waiting steps."""
    from algos.nav.vecenv import VecNavEnv

    n, T = 4, 40
    hp = A3CParams()
    k = hp.savn_interval
    vec = VecNavEnv(tiny(world, "savn").env_options("train"), n, list(range(n)))
    model = build_model("savn", None, 0, vec.feature_shape)
    torch.manual_seed(0)
    agent = Agent(model, n, hp, train=True)
    calls, real = [], agent._inner_step

    def spy(rows):
        calls.append((agent.clock, rows.tolist()))
        real(rows)

    agent._inner_step = spy
    try:
        ro = collect(agent, vec, T, torch.Generator().manual_seed(0), align=k)
    finally:
        vec.close()
    starts = torch.stack(ro.starts).numpy()
    valid, done = np.stack(ro.valid), np.stack(ro.done)
    assert (np.nonzero(starts)[0] % k == 0).all()
    expected = np.ones((T, n), bool)  # played unless ended and not yet restarted
    waiting = np.zeros(n, bool)
    inner = np.zeros(n, int)
    due = {}
    for t in range(T):
        if t % k == 0:
            waiting[:] = False
        expected[t] = ~waiting
        inner[starts[t]] = 0
        if (t + 1) % k == 0:  # clock t + 1: the envs that played the whole window adapt
            rows = [e for e in range(n) if expected[t, e] and not done[t, e] and inner[e] <
                    hp.savn_steps]
            if rows:
                due[t + 1] = rows
                inner[rows] += 1
        waiting |= done[t] & expected[t]
    np.testing.assert_array_equal(valid, expected)
    assert (~valid).any() and ro.frames == int(valid.sum())
    assert dict(calls) == due and len(calls) == len(due) >= 2
    loss, logs, _ = a2c_loss(model, ro, hp)
    ro.rewards = [np.where(v, r, 1e3).astype(np.float32)
                  for r, v in zip(ro.rewards, ro.valid, strict=True)]
    torch.testing.assert_close(a2c_loss(model, ro, hp)[0], loss, rtol=0, atol=0)
    logp = torch.log_softmax(torch.stack(ro.logits), 2)
    ent = -(logp.exp() * logp).sum(2)
    assert logs["entropy"] == pytest.approx(ent[torch.from_numpy(valid)].mean().item())


def test_gradient_sync_averages_in_rank_order():
    import multiprocessing as mp

    from algos.nav.train import GradSync

    model = torch.nn.Linear(3, 2)
    sync = GradSync(model, 2, mp.get_context("spawn"))
    grads = [(torch.randn(2, 3), torch.randn(2)) for _ in range(2)]
    for rank, (gw, gb) in enumerate(grads):
        model.weight.grad, model.bias.grad = gw, gb
        sync.write(rank, model)
    model.bias.grad = None
    sync.write(1, model)  # a parameter without gradient counts as zero
    sync.average_into(model)
    torch.testing.assert_close(model.weight.grad, (grads[0][0] + grads[1][0]) / 2)
    torch.testing.assert_close(model.bias.grad, grads[0][1] / 2)


def test_budget_parsing():
    assert parse_budget("2000episodes") == (2000, "episodes")
    assert parse_budget("1e6 frames") == (1e6, "frames")
    assert parse_budget("5k frames") == (5000, "frames")
    assert parse_budget("30minutes") == (30, "minutes")
    for bad in ("", "10", "ten episodes", "-5episodes", "5 parsecs", "0frames"):
        with pytest.raises(ValueError, match="budget"):
            parse_budget(bad)


def test_cli_errors_are_one_line_and_write_nothing(oih, world, tmp_path):
    out = tmp_path / "run"
    cache = ["--cache-dir", world["cache"], "--resolution", str(RES), "--rooms", "bathroom"]
    for args, msg in ((["--method", "dqn"], "unknown method"),
                      (["--budget", "7 parsecs"], "budget"),
                      (["--rooms", "garage"], "garage"),
                      (["--cache-dir", str(tmp_path / "none")], "cache"),
                      ([*cache, "--rollout", "60"], "at most 50"),
                      ([*cache, "--algorithm", "trpo"], "unknown algorithm"),
                      ([*cache, "--method", "savn", "--algorithm", "ppo"], "SAVN"),
                      ([*cache, "--device", "tpu"], "unknown device"),
                      ([*cache, "--device", "cuda", "--workers", "2"], "one learner process"),
                      ([*cache, "--features", "cells"], "unknown features"),
                      ([*cache, "--start-rule", "near"], "unknown start rule"),
                      ([*cache, "--dropout", "1.5"], "dropout must be within [0, 1)"),
                      ([*cache, "--sigma2-max", "-0.1"], "sigma2 max must not be negative"),
                      ([*cache, "--method", "foresi-int", "--subgoal-interval", "0"],
                       "sub-goal interval must be a positive"),
                      ([*cache, "--method", "foresi", "--subgoal-interval", "3"],
                       "--subgoal-interval is foresi-int's setting"),
                      ([*cache, "--ppo-clip", "0"], "ppo clip must be positive"),
                      ([*cache, "--ppo-epochs", "0"], "ppo epochs must be positive")):
        res = oih("nav", "train", "--out", str(out), *args)
        assert res.returncode != 0 and res.stderr.startswith("error:"), res.stderr
        assert msg in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert not out.exists()
    res = oih("nav", "eval", str(tmp_path / "missing"))
    assert res.returncode != 0 and res.stderr.startswith("error:")


def test_sigma2_max_sets_foresi_noise_and_zero_turns_it_off(oih, world, tmp_path):
    """`--sigma2-max` reaches eq 5.7: the run records it, and its noise variance per
    episode is max(σ²_max − ρ, 0) (0 throughout at 0; 0.9 − ρ at the default)."""
    base = ["nav", "train", "--method", "foresi", "--budget", "24episodes", "--workers", "0",
            "--envs", "4", "--rollout", "8", "--rooms", "bathroom", "--scenes", "1",
            "--val-every", "0", "--log-every", "6", "--resolution", str(RES),
            "--cache-dir", world["cache"]]
    for value, out in (("0", tmp_path / "off"), ("0.9", tmp_path / "on")):
        res = oih(*base, "--sigma2-max", value, "--out", str(out))
        assert res.returncode == 0, res.stderr
        meta = json.loads((out / "run.json").read_text())
        assert meta["config"]["hp"]["sigma2_max"] == float(value)
        prog = pd.read_csv(out / "progress.csv")
        expected = (0.9 - prog.sr / 100).clip(lower=0) if value == "0.9" else 0 * prog.sr
        # σ² of the episodes of each row: ρ moves within the row, so compare loosely
        assert (prog.sigma2 - expected).abs().max() < 0.2, prog[["sr", "sigma2"]]
        assert (prog.sigma2 == 0).all() == (value == "0")


def test_gve_graph_carries_observation_evidence_between_objects():
    from algos.nav.graph import GVEHead

    rng = np.random.default_rng(0)
    A = (rng.random((6, 6, 3)) < 0.5).astype(np.float32)
    A[:, :, -1] = np.eye(6)
    head = GVEHead(A, feat_dim=8, word_dim=4, node_dim=5, out_dim=3)
    f, words = torch.randn(2, 8), torch.randn(6, 4)

    def evidence():  # how the node embedding changes with the view
        e = head.node_embedding(f, words)
        return e[0] - e[1]

    before = evidence()
    with torch.no_grad():
        head.channel_logits[:] = torch.tensor([[9.0, -9.0, -9.0], [-9.0, 9.0, -9.0]])
    assert not torch.allclose(before, evidence(), atol=1e-4)  # the graph routes the view


def test_value_error_compares_the_critic_with_realised_returns(world, tmp_path):
    from algos.nav.eval import discounted_returns, value_error

    assert discounted_returns([-0.01, -0.01, 5.0], 0.5) == pytest.approx(
        [-0.01 - 0.005 + 1.25, -0.01 + 2.5, 5.0])
    run = train(tiny(world, "gve", val_every=0), tmp_path / "gve")
    table, n = value_error(run.path, episodes=2, checkpoint="latest", scenes=(26,),
                           min_trajectories=5)
    assert n == 6  # the 2-episode list played 3 times with new action seeds
    assert list(table.step) == list(range(len(table))) and table.n.iloc[0] == n
    assert (table.n.diff().dropna() <= 0).all()  # fewer trajectories last longer
    assert set(table.method) == {"gve"}
    with pytest.raises(ValueError, match="no critic"):
        value_error(train(tiny(world, "random", val_every=0), tmp_path / "r").path, 2,
                    "latest", scenes=(26,))


def test_evaluation_rows_do_not_depend_on_the_batch(world, tmp_path, monkeypatch):
    """The fixed episodes give the same rows whether 1 or 3 run at once (each episode
    samples from its own stream), SAVN's test-time adaptation, ForeSI's noise and Ours-RND's
    sub-goal included; Ours-INT's later sub-goals get η from their episode's stream too."""
    from algos.nav.eval import evaluate_model

    etas = []
    real_imagine = Agent._imagine

    def imagine(self, due, starts, target, noise):  # η of every sub-goal evaluation imagined
        if noise is not None:  # training draws its own
            etas.append(noise[due.nonzero().squeeze(1), :512].clone())
        return real_imagine(self, due, starts, target, noise)

    monkeypatch.setattr(Agent, "_imagine", imagine)
    for method in ("savn", "foresi", "foresi-rnd", "foresi-int"):
        hp = A3CParams(subgoal_interval=2)  # foresi-int: sub-goals within short episodes
        run = train(tiny(world, method, val_every=0, hp=hp), tmp_path / method)
        model, cfg, _ = load_run_model(run.path, "latest")
        options = {**cfg.env_options("test"), "scenes": (26,)}
        etas.clear()
        rows = [evaluate_model(model, options, 4, seed=0, hp=cfg.hp, envs=k, sigma2=0.5)
                for k in (1, 3)]
        keys = ["episode", "success", "steps", "return"]
        assert [{k: r[k] for k in keys} for r in rows[0]] == \
            [{k: r[k] for k in keys} for r in rows[1]]
        if "foresi" in method:
            # every sub-goal of a played episode has its η (the slots left idle at the end
            # of the 3-env run imagine too, with none): one per episode, or one every 2
            # of its steps
            drawn = int((torch.cat(etas).abs().amax(1) > 0).sum())
            per = [math.ceil(r["steps"] / 2) if method == "foresi-int" else 1
                   for r in rows[0]]
            assert drawn == 2 * sum(per), (method, drawn, per)
            if method == "foresi-int":
                assert sum(per) > len(rows[0])  # some episode imagined again


@pytest.mark.slow
def test_a2c_learns_every_bathroom_target_of_four_scenes_well_above_random(tmp_path_factory):
    """Learning regression (fixed seed, one process, about 3 minutes on the 2-core machine,
    most of it training): the batched A2C trainer (A3C's loss, default lr 1e-4) on
    bathrooms 1-4, all four bathroom targets, success within 1.5 m, far starts, 300k
    frames, reading the (128, 4, 4) maps of an encoder trained (in float32, so that every
    CPU trains the same one) on 100 views of those scenes for 4 epochs (held-out mAP 60 %).
    As the results do, it evaluates best.pt, the checkpoint of the best validation SR
    (40 episodes of bathrooms 21-22 every 500 episodes), on the same 200 fixed training
    episodes as random, and asks for 20 points above random.

    Why best.pt and 300k frames: training SR swings, and at 200k frames the latest
    checkpoint landed wherever the swing was. Measured on 2026-12-24 (2-core AMD EPYC VM,
    random 4.0 %) at 200k frames, latest.pt: seeds 0 / 1 / 2 27.5 / 3.0 / 34.5 % (seed 1
    scored 31.0 % at 190k and 4.5 % at 196k: a few updates turned it into a policy that
    never stops), and 20.5 % for seed 0 with the bfloat16 encoder that CPUs with bfloat16
    units trained. At 300k frames, latest.pt / best.pt: seed 0 40.5 / 35.5, seed 1 34.0 /
    34.5, seed 2 34.5 / 38.0, seed 3 5.5 / 33.0 (`pytest -s` prints the figures). Before
    the cast room shell (the same views but for TinyRenderer's black specks and seams), this
    test at 200k frames and latest.pt scored 27.0 % (2026-12-24, AVX2 VM, float32 encoder)
    and 32.0 % (bfloat16 encoder). A change to the trainer that moves these figures should
    re-measure."""
    from algos.nav.eval import evaluate_model
    from navsim.cache import build, settings_for
    from navsim.perception import PerceptionConfig, train_encoder

    scenes, val_scenes = (1, 2, 3, 4), (21, 22)
    root = tmp_path_factory.mktemp("learn")
    enc = root / "encoder.pt"
    train_encoder(PerceptionConfig(views_per_scene=100, val_views_per_scene=10, epochs=4,
                                   rooms=("bathroom",), train_scenes=scenes,
                                   val_scenes=(21,), workers=1, threads=1, bf16=False), enc)
    build(root / "cache", settings_for(128, str(enc)),
          [("bathroom", i) for i in scenes + val_scenes], images=False,
          encoder_path=str(enc), workers=1)
    cfg = NavTrainConfig(method="a3c", seed=0, budget="300000frames", workers=0,
                         rooms=("bathroom",), scenes=scenes, val_scenes=val_scenes, setup=2,
                         start_rule="far", val_every=500, val_episodes=40, log_every=500,
                         checkpoint_every=100000, cache_dir=str(root / "cache"))
    run = train(cfg, root / "run")
    model, tcfg, used = load_run_model(run.path, "best")
    assert used == "best"
    sr, per_target = {}, {}
    for name, m in (("a3c", model), ("random", None)):
        rows = evaluate_model(m, tcfg.env_options("train"), 200, seed=0, hp=tcfg.hp)
        assert len(rows) == 200
        assert {r["target"] for r in rows} == set(TARGETS["bathroom"])
        sr[name] = 100 * np.mean([r["success"] for r in rows])
        per_target[name] = pd.DataFrame(rows).groupby("target").success.mean().round(2)
    print(f"SR {sr}; per target {per_target['a3c'].to_dict()}")  # shown with pytest -s
    assert sr["a3c"] >= sr["random"] + 20, (sr, per_target)


@pytest.mark.parametrize("envs,rollout", [(4, 8), (6, 5)])
def test_the_roofline_counts_the_a3c_rollouts_products(world, envs, rollout):
    """The bench's FLOPs per training frame against the A3C model's arithmetic, derived
    by hand: the rollout's forward in the graph, the backward of the loss (twice the
    forward, but no gradient of the frozen features nor of the state entering the
    rollout), once per rollout the target table and the gates' share of every target and
    previous action (`lstm_chain`: the steps multiply only the visual input), and the
    bootstrap step without gradient (the whole input, through the plain cell)."""
    from algos.nav.bench import training_flops_per_frame
    from algos.nav.model import HIDDEN, MAP_CHANNELS, N_ACTIONS, WORD_DIM
    from algos.nav.train import feature_shape
    from navsim.catalog import CATEGORIES

    # 3 rollouts of at most 8 steps end no episode by truncation (50 steps), so no
    # truncation's bootstrap step enters the count
    cfg = tiny(world, "a3c", envs=envs, rollout=rollout)
    C, H, W = feature_shape(cfg.env_options("train"))
    conv = 2 * H * W * C * MAP_CHANNELS  # the 1x1 convolution over the cells
    visual = 2 * MAP_CHANNELS * H * W * 256
    gates = 4 * HIDDEN
    chained = visual + 2 * (256 + HIDDEN) * gates  # per step: visual input and h only
    step = visual + 2 * (256 + 256 + 10 + HIDDEN) * gates  # the plain cell's whole input
    heads = 2 * HIDDEN * (6 + 1)  # actor and critic
    goal = 2 * (WORD_DIM * 512 + 512 * 256)  # one target's word vector -> LSTM input
    tables = 2 * (len(CATEGORIES) * 256 + (N_ACTIONS + 1) * 10) * gates
    frames = envs * rollout
    per_rollout = (frames * (2 * conv + 3 * chained + 3 * heads)
                   + 3 * len(CATEGORIES) * goal + 3 * tables
                   - envs * 2 * HIDDEN * gates
                   + envs * (conv + step + goal))
    assert training_flops_per_frame(cfg, rollouts=3) == pytest.approx(per_rollout / frames,
                                                                      rel=1e-3)
