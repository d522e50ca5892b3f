"""Driving training end to end (IPPO, CoPO, NePO): rollout fragments with truncation
bootstrap, finite losses, checkpoints, --resume, evaluation records and NePO's MI
gradient. Small populations and short episodes keep each test to seconds."""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
import torch

from algos.checkpoint import load_checkpoint, save_checkpoint
from algos.copo import LCFDistribution, lcf_input
from algos.drive.batch import build_batch
from algos.drive.eval import EvalConfig, default_out, evaluate
from algos.drive.train import (
    REWARDS,
    TrainConfig,
    Trainer,
    config_from_dict,
    env_options_for,
    policy_spec,
    train,
    validate,
)
from algos.drive.workers import Collector, Fragment, PolicySpec, build_policy
from algos.nepo import PAIR_FIELDS, CrossEmpowerment, NePOConfig
from algos.ppo import PPOConfig, adapt_kl_coef
from reports.drive_tables import drive_table
from sumo_nets.observe import obs_size

SMALL = {"scenario": "bottleneck", "num_agents": 4, "horizon": 30, "end_factor": 2,
         "batch_size": 512}
LOSSES = ("policy_loss", "value_loss", "entropy", "approx_kl")


pytestmark = pytest.mark.usefixtures("one_thread")


def _progress(path):
    return pd.read_csv(path / "progress.csv")


def _finite(frame, cols):
    for col in cols:
        assert np.isfinite(frame[col].to_numpy(dtype=float)).all(), col


def test_fragment_segments_and_bootstrap():
    spec = PolicySpec(obs_size(72, 4))
    col = Collector("bottleneck", {"num_agents": 4, "horizon": 20, "end_factor": 2}, spec,
                    seed=3, worker=0)
    try:
        frag = col.collect(600)  # crosses at least one episode cut (40 decisions)
    finally:
        col.close()
    assert len(frag.keys) >= 600 and frag.obs.shape[1] == spec.obs_dim
    assert frag.episodes, "an env episode should have ended"
    ends = frag.terminated | frag.truncated
    assert not (frag.terminated & frag.truncated).any()
    for key in np.unique(frag.keys):
        rows = np.flatnonzero(frag.keys == key)
        assert ends[rows[-1]], "every segment ends with a flagged step"
        assert not ends[rows[:-1]].any(), "an agent acts only while alive"
        # inside a segment, V(o_{t+1}) is the agent's next row's value
        np.testing.assert_allclose(frag.next_values[rows[:-1]], frag.values[rows[1:]])
    assert (frag.next_values[frag.terminated] == 0).all()
    # truncated ends (episode cut and fragment end) bootstrap from V(final obs) != 0
    assert frag.truncated.sum() >= 4
    assert (frag.next_values[frag.truncated] != 0).all()


def test_rollout_log_probs_and_values_are_the_learners_at_the_loaded_parameters():
    """A worker acts with the parameters it was last sent (a numpy copy of the policy):
    the learner's policy, given those parameters, gives each stored action the fragment's
    log-probability and each observation its values, and the actions are mean + std·eps
    of that policy. Parameters far from the initial ones, so a stale copy would show."""
    cfg = TrainConfig(method="nepo", **SMALL)
    opts = env_options_for(cfg)
    spec = policy_spec(cfg, opts)
    col = Collector(cfg.scenario, opts, spec, seed=3, worker=0)
    torch.manual_seed(11)
    learner = build_policy(spec)
    with torch.no_grad():
        for p in learner.parameters():
            p.add_(0.2 * torch.randn_like(p))
    try:
        col.load({k: v.numpy() for k, v in learner.state_dict().items()}, (0.0, 0.0))
        frag = col.collect(300)
    finally:
        col.close()
    obs, raw = torch.as_tensor(frag.obs), torch.as_tensor(frag.raw)
    with torch.no_grad():
        log_prob, _, values = learner.evaluate(obs, raw, torch.as_tensor(frag.central))
        dist = learner.distribution(obs)
    np.testing.assert_allclose(frag.log_prob, log_prob.numpy(), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(frag.values, values.numpy(), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(frag.raw, (dist.mean + dist.std * torch.as_tensor(frag.eps))
                               .numpy(), rtol=1e-5, atol=1e-5)


def test_ippo_two_workers_checkpoint_and_resume(tmp_path):
    out = tmp_path / "ippo"
    cfg = TrainConfig(method="ippo", steps=1024, workers=2, seed=1, snapshot_every=1,
                      **SMALL)
    run = train(cfg, out)
    assert run.status == "complete"
    prog = _progress(out)
    assert list(prog["update"]) == [1, 2]
    _finite(prog, LOSSES + ("fps", "agent_return"))
    # checkpoint round trip: the stored model is the trainer's model after the run
    payload = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert payload["counters"]["update"] == 2
    assert payload["counters"]["steps"] == prog["steps"].iloc[-1]
    trainer = Trainer(cfg)
    before = {k: v.clone() for k, v in trainer.policy.state_dict().items()}
    trainer.load(payload)
    for k, v in trainer.policy.state_dict().items():
        torch.testing.assert_close(v, payload["model"][k])
    assert any(not torch.equal(before[k], payload["model"][k]) for k in before)
    snaps = sorted(p.name for p in (out / "checkpoints" / "snapshots").iterdir())
    assert snaps == ["update-000001.pt", "update-000002.pt"]
    snap = load_checkpoint(out / "checkpoints" / "snapshots" / snaps[-1])
    assert "optimizer" not in snap and snap["counters"] == payload["counters"]
    assert all(torch.equal(snap["model"][k], v) for k, v in payload["model"].items())
    assert not (out / "checkpoints" / "best.pt").exists()  # no pick by training return
    assert any(p.name.startswith("events") for p in (out / "tb").iterdir())
    # --resume continues counters and appends to progress.csv
    run = train(TrainConfig(method="ippo", steps=2048, workers=2, seed=1, **SMALL), out,
                resume=True)
    prog = _progress(out)
    assert list(prog["update"]) == [1, 2, 3, 4]
    assert prog["steps"].is_monotonic_increasing and prog["steps"].iloc[-1] >= 2048
    assert run.status == "complete" and run.meta["updates"] == 4
    episodes = pd.read_csv(out / "episodes.csv")
    assert episodes["episode"].is_monotonic_increasing


def test_copo_updates_lcf(tmp_path):
    out = tmp_path / "copo"
    train(TrainConfig(method="copo", steps=1024, workers=1, seed=2, **SMALL), out)
    prog = _progress(out)
    _finite(prog, LOSSES + ("lcf_mean", "lcf_std"))
    payload = load_checkpoint(out / "checkpoints" / "latest.pt")
    spec = payload["spec"]
    assert spec["value_heads"] == ("ego", "neighbour", "global")
    assert spec["lcf_obs"] and spec["obs_dim"] == obs_size(72, 4) + 1  # (φ+1)/2 as input
    lcf = LCFDistribution()
    lcf.load_state_dict(payload["lcf"])
    mu = float(lcf.mean.detach())
    assert mu == pytest.approx(math.tanh(float(payload["lcf"]["mean_param"])))
    # the reference's schedule: lcf_iterations (5) passes over each batch in minibatches of
    # PPO's size, one Adam step each (not one step per update)
    rows = prog["steps"].diff().fillna(prog["steps"].iloc[0]).astype(int)
    expected = sum(5 * math.ceil(n / 512) for n in rows)
    steps = {int(v["step"]) for v in payload["lcf_optimizer"]["state"].values()}
    assert steps == {expected} and expected >= 10
    # evaluation gives every agent the trained mean LCF
    ev = evaluate(out, EvalConfig(episodes=1, workers=0, trajectory_every=0), force=True)
    assert ev.config["lcf"] == pytest.approx(mu)
    assert len(ev.read_table("episodes.csv"))


def _synthetic_copo_fragment(trainer, n, gen, first_key, nei_sign, blind=False):
    """n one-step agent lives (each its own segment, terminated) acted by the trainer's
    policy on random observations with φ from its LCF, observed as (φ+1)/2. Values are 0,
    so each advantage is the reward: A_ego = 0; A_G = 1 + ε₀ (the global objective gains
    with the first action's noise); A_nei = 1 + nei_sign·ε₀, clearly positive on
    average and, for nei_sign = 1, where the global objective gains. ``blind``: A_G =
    A_nei = 1 + η with η drawn apart from the actions, so no policy step can raise the
    global objective and no LCF is better than another."""
    phi = trainer.lcf.sample(n, gen)
    env_obs = torch.rand(n, trainer.spec.obs_dim - 1, generator=gen)
    obs = torch.cat([env_obs, lcf_input(phi)[:, None]], dim=1)
    with torch.no_grad():
        dist = trainer.policy.distribution(obs)
        eps = torch.randn(dist.mean.shape, generator=gen)
        raw = dist.mean + dist.std * eps
        log_prob = dist.log_prob(raw)
    e0 = eps[:, 0].double().numpy()
    rewards = np.stack([np.zeros(n), 1.0 + nei_sign * e0, 1.0 + e0], axis=1)
    if blind:
        eta = torch.randn(n, generator=gen).double().numpy()
        rewards = np.stack([np.zeros(n), 1.0 + eta, 1.0 + eta], axis=1)
    zeros = np.zeros((n, 3), np.float32)
    return Fragment(obs=obs.numpy(), raw=raw.numpy(), eps=eps.numpy(),
                    log_prob=log_prob.numpy(), values=zeros, next_values=zeros,
                    rewards=rewards, phi=phi.numpy(),
                    keys=np.arange(first_key, first_key + n, dtype=np.int64),
                    terminated=np.ones(n, bool), truncated=np.zeros(n, bool), central=None,
                    env_steps=1)


@pytest.mark.parametrize("nei_sign", [1.0, -1.0])
def test_copo_lcf_mean_moves_towards_the_neighbours_when_they_help(nei_sign):
    """The production update (``Trainer.learn``: batch, PPO, the default cross-fitted LCF
    meta-update) on batches
    where the neighbours' advantage is high exactly where the global advantage is (and
    A_ego = 0) moves μ pro-social; anti-aligned, anti-social.

    Measured (5 updates of 2048 rows with the defaults: 5 passes x 4 minibatches = 20
    Adam steps at lr 1e-4 per update): μ rose by 0.0087-0.0093 over seeds 0-2 (this seed:
    +0.0093, anti-aligned −0.0088), every update in the same direction. Five Adam steps
    per update (the schedule before CoPO followed the reference) moved it 0.0023-0.0024,
    below the 0.0045 asserted."""
    cfg = TrainConfig(method="copo", seed=0, **{**SMALL, "batch_size": 2048})
    trainer = Trainer(cfg)
    gen = torch.Generator().manual_seed(100)
    mus = [trainer.lcf_params()[0]]
    for k in range(5):
        trainer.learn([_synthetic_copo_fragment(trainer, 2048, gen, 2048 * k, nei_sign)])
        mus.append(trainer.lcf_params()[0])
    steps = np.diff(mus) * nei_sign
    assert (steps > 0).all(), mus
    assert nei_sign * (mus[-1] - mus[0]) >= 0.0045, mus


def _lcf_means(form, updates, **fragment):
    cfg = TrainConfig(method="copo", seed=0, lcf_gradient=form, **{**SMALL, "batch_size": 2048})
    trainer = Trainer(cfg)
    gen = torch.Generator().manual_seed(100)
    mus = [trainer.lcf_params()[0]]
    for k in range(updates):
        trainer.learn([_synthetic_copo_fragment(trainer, 2048, gen, 2048 * k, **fragment)])
        mus.append(trainer.lcf_params()[0])
    return np.array(mus)


def test_lcf_meta_gradient_forms_on_batches_where_no_lcf_helps():
    """Advantages drawn apart from the actions (A_G = A_nei, A_ego = 0): no LCF is better.
    The per-sample form still raises μ at every update, by its rows' own terms g_i·∇log π_i
    times A_nei,i (measured: +0.008 to +0.012 over 8 updates for seeds 0-2, every update
    up); cross-fitted, g comes from other agents and μ wanders (−0.0024 to +0.0019, steps
    of both signs), as does the reference's product of means (−0.0022 to +0.0010)."""
    biased = np.diff(_lcf_means("per-sample", 6, nei_sign=1.0, blind=True))
    assert (biased > 0).all() and biased.sum() > 0.005, biased
    for form in ("cross-fit", "reference"):
        steps = np.diff(_lcf_means(form, 6, nei_sign=1.0, blind=True))
        assert abs(steps.sum()) < 0.5 * biased.sum(), (form, steps)
        assert (steps > 0).any() and (steps < 0).any(), (form, steps)


def test_reference_lcf_gradient_does_not_tell_helping_from_harming_neighbours():
    """The reference's loss is (∇L_G · ∇ mean log π) · mean A_φ: both factors are means,
    so which rows the neighbours gain on is lost, and ∇ mean log π of on-policy actions is
    zero-mean noise. On batches built to favour the neighbours and to oppose them (the same
    seed) μ moves little and the same way: measured +0.0015 and +0.0009 for seed 0, where
    the cross-fitted form moves +0.0093 and −0.0089 (at least 0.0045 is asserted there)."""
    up = _lcf_means("reference", 5, nei_sign=1.0)
    down = _lcf_means("reference", 5, nei_sign=-1.0)
    assert max(abs(up[-1] - up[0]), abs(down[-1] - down[0])) < 0.0045, (up, down)


def _lcf_only_params(spec, lcf_weight):
    """A CoPO policy whose actor reads the LCF column only (weight `lcf_weight` on it),
    with an output layer large enough that the action follows."""
    policy = build_policy(spec)
    with torch.no_grad():
        first = policy.actor[0].weight
        first[:, :-1] = 0.0
        first[:, -1] = lcf_weight
        policy.actor[-1].weight.mul_(300.0)
    return {k: v.numpy().copy() for k, v in policy.state_dict().items()}


def test_copo_actor_observes_its_lcf():
    """Collection, the PPO batch and evaluation append (φ+1)/2 to the observation: with
    the same observation, an actor that reads only that column acts differently for
    φ = −1 and φ = 1 (and the same when the column's weight is 0)."""
    cfg = TrainConfig(method="copo", **SMALL)
    opts = env_options_for(cfg)
    spec = policy_spec(cfg, opts)
    col = Collector(cfg.scenario, opts, spec, seed=3, worker=0)
    try:
        params = _lcf_only_params(spec, 2.0)
        frags = []
        for phi in (-1.0, 1.0):
            col.obs = {}  # restart the same env episode: the same first observation
            col.load(params, (phi, 0.0))
            frags.append(col.collect(1))
        lo, hi = frags
        assert len(lo.keys) == len(hi.keys) > 0
        np.testing.assert_array_equal(lo.obs[:, :-1], hi.obs[:, :-1])
        assert (lo.obs[:, -1] == 0.0).all() and (hi.obs[:, -1] == 1.0).all()
        sigma = torch.exp(torch.as_tensor(params["log_std"])).numpy()
        mean_lo, mean_hi = lo.raw - sigma * lo.eps, hi.raw - sigma * hi.eps
        assert np.abs(mean_lo - mean_hi).min() > 0.1
        batch = build_batch([lo], spec.value_heads, "copo", 0.99, 0.95)
        torch.testing.assert_close(batch.ppo.obs[:, -1], (batch.phi + 1) / 2)
        # evaluation: the loaded mean LCF is the input, so the trajectories follow it
        for weight, differ in ((2.0, True), (0.0, False)):
            trajs = []
            for phi in (-1.0, 1.0):
                col.load(_lcf_only_params(spec, weight), (phi, 0.5))
                trajs.append(col.run_episode(seed=5, trajectory_every=1)[1])
            assert (trajs[0] != trajs[1]) == differ
    finally:
        col.close()


def test_kl_penalty_coefficient_adapts_is_logged_and_resumes(tmp_path):
    out = tmp_path / "ippo-kl"
    cfg = TrainConfig(method="ippo", steps=1536, workers=0, seed=6,
                      ppo=PPOConfig(kl_coef=0.2, kl_target=0.01), **SMALL)
    train(cfg, out)
    p = _progress(out)
    assert p["kl_coef"].iloc[0] == 0.2  # the first update runs with the initial β
    # each next β is RLlib's rule applied to the previous update's KL
    for prev, nxt in zip(p.itertuples(), p.iloc[1:].itertuples(), strict=False):
        assert nxt.kl_coef == pytest.approx(adapt_kl_coef(prev.kl_coef, prev.approx_kl, 0.01))
    last = load_checkpoint(out / "checkpoints" / "latest.pt")["counters"]["kl_coef"]
    assert last == pytest.approx(adapt_kl_coef(p["kl_coef"].iloc[-1], p["approx_kl"].iloc[-1],
                                               0.01))
    train(dataclasses.replace(cfg, steps=2048), out, resume=True)
    assert _progress(out)["kl_coef"].iloc[len(p)] == pytest.approx(last)
    plain = tmp_path / "ippo"
    train(TrainConfig(method="ippo", steps=512, workers=0, seed=6, **SMALL), plain)
    assert "kl_coef" not in _progress(plain).columns  # runs without it keep their columns


def test_ippo_central_critic(tmp_path):
    out = tmp_path / "ippo-cc"
    train(TrainConfig(method="ippo", central_critic=True, steps=512, workers=0, seed=5,
                      **SMALL), out)
    _finite(_progress(out), LOSSES)
    spec = load_checkpoint(out / "checkpoints" / "latest.pt")["spec"]
    assert spec["central"] == "nbr_mean" and spec["central_dim"] == spec["obs_dim"] + 1


def test_nepo_end_to_end_and_decentralised_eval(tmp_path):
    out = tmp_path / "nepo"
    # an H shorter than the small episodes' 30-decision life cap, so pairs resolve at t+H
    # (at the default H = 50 every pair's neighbour would time out first)
    cfg = TrainConfig(method="nepo", steps=1536, workers=0, seed=3,
                      nepo=NePOConfig(mi_horizon=10), **{**SMALL, "num_agents": 6})
    train(cfg, out)
    prog = _progress(out)
    _finite(prog, LOSSES + ("extra_loss", "mine_bound"))
    assert np.isfinite(prog["mi"].iloc[-1])  # estimated once MINE has been trained
    payload = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert payload["env_options"]["central"] == "nbr_sa"
    spec = payload["spec"]
    assert spec["obs_dim"] == obs_size(72, 4)  # the actor never reads shared SA
    assert spec["central"] == "nbr_sa" and spec["central_dim"] == 4
    replay = payload["nepo"]["replay"]
    assert replay and replay["obs"].shape[1] == spec["obs_dim"]
    assert set(replay) == set(PAIR_FIELDS) and (replay["std"] > 0).all()
    # raw = mean + std·ε: the stored Gaussian is the one that drew the action
    torch.testing.assert_close(replay["raw"], replay["mean"] + replay["std"] * replay["eps"],
                               rtol=1e-5, atol=1e-5)
    resumed = Trainer(cfg)
    resumed.load(payload)
    torch.testing.assert_close(resumed.ce.replay["sa"], replay["sa"])
    ev = evaluate(out, EvalConfig(episodes=1, emotion="both", workers=0,
                                  irrational_fraction=1.0), force=True)
    assert ev.config["env_options"]["central"] == "none"
    assert ev.config["method"] == "nepo" and ev.config["emotion"] == "both"
    assert len(ev.read_table("episodes.csv"))


def test_nepo_pairs_resolve_at_t_plus_h_or_at_the_neighbours_end():
    """A pair (o_i(t), a_i(t), SA_j) takes SA_j at t+H, or at j's end when j terminates
    before t+H (kept, not dropped); a listed neighbour that no longer drives is skipped;
    pairs pending at a truncation (the episode cut) stay unresolved and are dropped by
    the next reset."""
    col = Collector.__new__(Collector)  # the pair book-keeping only: no env
    col.mi_horizon, col.mi_pairs, col.t = 3, 1, 0
    col.rng, col.pending = np.random.default_rng(0), {}
    col.infos = {"a": {"neighbours": ["a", "j"]}, "b": {"neighbours": ["k"]},
                 "c": {"neighbours": ["gone"]}, "j": {"neighbours": []},
                 "k": {"neighbours": []}}
    agents = ["a", "b", "c", "j", "k"]
    x, act = np.arange(5.0)[:, None] * np.ones((5, 3)), np.ones((5, 2))
    col._queue_pairs(agents, x, act, act, 0.5 * act, 0.2 * act)
    assert set(col.pending) == {"j", "k"}  # "gone" is not acting
    pairs = {k: [] for k in PAIR_FIELDS}
    col.t = 1  # j crashes at t = 1 < t+H = 3
    col._resolve_pairs({"j": {"sa": 0.3}, "k": {"sa": 0.9}}, {"j": True, "k": False}, pairs)
    assert pairs["sa"] == [0.3] and pairs["obs"][0][0] == 0.0  # a's pair, j's SA at its end
    np.testing.assert_array_equal(pairs["mean"][0], [0.5, 0.5])
    np.testing.assert_array_equal(pairs["std"][0], [0.2, 0.2])
    col.t = 2
    col._resolve_pairs({"k": {"sa": 0.8}}, {"k": False}, pairs)
    assert len(pairs["sa"]) == 1  # k's pair is due at t = 3
    col.t = 3
    col._resolve_pairs({"k": {"sa": 0.7}}, {"k": False}, pairs)
    assert pairs["sa"] == [0.3, 0.7] and pairs["obs"][1][0] == 1.0 and not col.pending
    # still driving before t+H: no pair yet
    col.t = 3
    col._queue_pairs(["a", "j"], x[:2], act[:2], act[:2], act[:2], act[:2])
    col.t = 4
    col._resolve_pairs({"j": {"sa": 0.1}}, {"j": False}, pairs)
    assert len(pairs["sa"]) == 2 and "j" in col.pending
    # j leaves by its life cap (truncated, gone from infos) before t+H: its pairs are
    # dropped, since SA_j(t+H) is never observed
    col.t = 5
    col._resolve_pairs({}, {}, pairs)
    assert len(pairs["sa"]) == 2 and "j" not in col.pending


def test_nepo_mi_term_gradient(assert_gradient_matches_central_differences):
    """The MI term's gradient to the actor and log σ is the central difference of the same
    loss through a = tanh(μ(o) + σ·ε), the rollout noise ε fixed; the critic gets none.

    In float64 with h = 1e-4 the differences are within 6e-13 of the gradient; the entries
    checked are 1e-8 (first layer: the output gain is 0.01) to 6e-5, so rel 1e-4 with
    abs 1e-12 leaves ≥ 7× margin and a cut path (gradient 0) fails. T's LeakyReLU kinks make
    the loss piecewise smooth: the output bias and log σ shift all 256 rows' actions by
    about h, and at h = 1e-4 some rows crossed a kink (actor.4.bias 0.2 % off on one
    machine), so those take h = 1e-6, where their gradients (≈ 6e-5) stay far above the
    rounding of f / h."""
    torch.manual_seed(0)
    cfg = TrainConfig(method="nepo", **SMALL)
    spec = policy_spec(cfg, env_options_for(cfg))
    policy = build_policy(spec)
    ce = CrossEmpowerment(spec.obs_dim, 2, NePOConfig(), torch.Generator().manual_seed(0))
    n = 256
    obs = torch.rand(n, spec.obs_dim)
    eps = torch.randn(n, 2)
    with torch.no_grad():
        dist = policy.distribution(obs)
        raw = dist.mean + dist.std * eps
    sa = torch.sigmoid(3 * torch.tanh(raw[:, 0]))  # neighbour SA depends on the action
    ce.add([{"obs": obs.numpy(), "raw": raw.numpy(), "eps": eps.numpy(),
             "mean": dist.mean.numpy(), "std": dist.std.numpy(), "sa": sa.numpy()}])
    ce.train()
    # float64 copies of the policy, T and the fresh pairs, for the finite differences
    policy.double()
    ce.mine.double()
    ce.fresh = {k: v.double() for k, v in ce.fresh.items()}

    def mi_loss():
        ce.gen.manual_seed(7)  # the same minibatch and marginal noise on every call
        return ce.extra_loss(policy)(torch.arange(n))

    policy.zero_grad()
    mi_loss().backward()
    params = dict(policy.named_parameters())
    assert_gradient_matches_central_differences(
        mi_loss, params, [("actor.0.weight", (2, 1)), ("actor.0.bias", (5,)),
                          ("actor.2.weight", (3, 7)), ("actor.4.weight", (1, 3))],
        1e-4, floor=1e-9, rel=1e-4, abs_tol=1e-12)
    # the output bias and log σ move every row's action by the whole step: a smaller one
    assert_gradient_matches_central_differences(
        mi_loss, params, [("actor.4.bias", (0,)), ("log_std", (0,)), ("log_std", (1,))],
        1e-6, floor=1e-9, rel=1e-4, abs_tol=1e-12)
    assert all(p.grad is None for p in policy.critic.parameters())
    # at evaluation the actor reads o_i only; its Jacobian in o_i is the central
    # difference's (each row's largest entry ≈ 2.5e-3, far above atol: a cut fails)
    full = torch.cat([obs[:4], torch.rand(4, spec.central_dim)], 1).double()
    full.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda o: policy.distribution(o[:, : spec.obs_dim]).mode,
                                    (full,), eps=1e-6, atol=1e-10, rtol=1e-6)


@pytest.mark.parametrize("marginal", ["conditional", "shuffled"])
def test_nepo_mi_term_equals_the_plain_formula(marginal):
    """extra_loss computes T's x half once per update and holds T fixed: the same loss
    and the same policy gradient as the DV bound written out per minibatch, whose
    marginal actions are a′ = tanh(μ_θ(o) + σ_θ·ε′), ε′ drawn after the minibatch's
    pick from the same generator (reparameterised: the gradient reaches θ through a′),
    or, with the shuffled marginal, the minibatch's own actions permuted."""
    torch.manual_seed(1)
    cfg = TrainConfig(method="nepo", **SMALL)
    spec = policy_spec(cfg, env_options_for(cfg))
    policy = build_policy(spec)
    n = 700
    obs, eps, sa = torch.rand(n, spec.obs_dim), torch.randn(n, 2), torch.rand(n)
    ce = CrossEmpowerment(spec.obs_dim, 2, NePOConfig(marginal=marginal),
                          torch.Generator().manual_seed(0))
    ce.add([{"obs": obs.numpy(), "raw": eps.numpy(), "eps": eps.numpy(),
             "mean": np.zeros((n, 2), np.float32), "std": np.ones((n, 2), np.float32),
             "sa": sa.numpy()}])
    ce.train()
    fast = ce.extra_loss(policy)
    ce.mine.zero_grad(set_to_none=True)
    ce.gen.manual_seed(5)
    losses, grads = [], []
    for _ in range(2):  # two minibatches: the cached x half is reused
        policy.zero_grad()
        loss = fast(torch.arange(4))
        loss.backward()
        losses.append(loss.item())
        grads.append([p.grad.clone() for p in policy.actor.parameters()] + [policy.log_std.grad])
    assert all(p.grad is None for p in ce.mine.parameters())
    g = torch.Generator().manual_seed(5)
    x_all = torch.cat([obs, sa.unsqueeze(-1)], dim=-1)
    for k in range(2):
        policy.zero_grad()
        pick = torch.randperm(n, generator=g)[:512]
        dist = policy.distribution(obs[pick])
        action = torch.tanh(dist.mean + dist.std * eps[pick])
        if marginal == "conditional":
            other = torch.tanh(dist.mean + dist.std * torch.randn(len(pick), 2, generator=g))
        else:
            other = action[torch.randperm(len(pick), generator=g)]
        tj = ce.mine.net(torch.cat([x_all[pick], action], -1)).squeeze(-1)
        tm = ce.mine.net(torch.cat([x_all[pick], other], -1)).squeeze(-1)
        bound = tj.mean() - (torch.logsumexp(tm, 0) - math.log(tm.shape[0]))
        loss = -ce.cfg.mi_coef * bound
        loss.backward()
        assert losses[k] == pytest.approx(loss.item(), rel=1e-5, abs=1e-7)
        plain = [p.grad for p in policy.actor.parameters()] + [policy.log_std.grad]
        for a, b in zip(grads[k], plain, strict=True):
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-7)

def test_runs_recorded_before_the_respawn_option_resume_and_evaluate_as_they_ran(tmp_path):
    old = config_from_dict({"scenario": "bottleneck", "method": "ippo"})
    assert old.respawn_slots == "any" and TrainConfig().respawn_slots == "entry"
    assert old.delay_done == 0
    out = tmp_path / "ippo"
    train(TrainConfig(method="ippo", steps=512, workers=0, seed=7, **SMALL), out)
    path = out / "checkpoints" / "latest.pt"
    payload = load_checkpoint(path)
    assert payload["env_options"]["respawn_slots"] == "entry"
    assert payload["env_options"]["delay_done"] == 0
    # make it a checkpoint of a run recorded before the options
    for key in ("respawn_slots", "delay_done"):
        del payload["env_options"][key], payload["config"][key]
    save_checkpoint(path, payload)
    quick = {"episodes": 1, "workers": 0, "horizon": 20, "end_factor": 2}
    ev = evaluate(out, EvalConfig(**quick))
    # each folder names the protocol it overrides (-h20-ef2: horizon and cut)
    assert ev.path == out / "eval" / "off-h20-ef2"
    assert ev.config["env"]["respawn_slots"] == "any"
    assert ev.config["env"]["delay_done"] == 0
    # and it records the checkpoint's training settings as the trainer reads them
    assert ev.config["training"]["respawn_slots"] == "any"
    assert (ev.config["training"]["seed"], ev.config["training"]["steps"]) == (7, 512)
    ev = evaluate(out, EvalConfig(**quick, respawn_slots="entry"))
    assert ev.path == out / "eval" / "off-h20-ef2-entry"
    assert ev.config["env"]["respawn_slots"] == "entry"
    # a table's protocol may keep ended agents on the road: its own folder, recorded
    ev = evaluate(out, EvalConfig(**quick, delay_done=25))
    assert ev.path == out / "eval" / "off-h20-ef2-delay25"
    assert ev.config["env"]["delay_done"] == 25
    # so may the emotion model of its noisy evaluation
    stall = evaluate(out, EvalConfig(**quick, emotion="act"))
    ablation = evaluate(out, EvalConfig(**quick, emotion="act", emotion_model="peak-drop"))
    assert ablation.path == out / "eval" / "act-h20-ef2-peak-drop"
    assert (stall.config["env"]["emotion_model"], ablation.config["env"]["emotion_model"]) \
        == ("stall", "peak-drop")
    table = drive_table([out / "eval" / "off-h20-ef2", stall.path, ablation.path])
    assert list(table["Emotion model"]) == ["-", "stall", "peak-drop"]
    with pytest.raises(ValueError, match="unknown emotion model 'calm'"):
        evaluate(out, EvalConfig(**quick, emotion="act", emotion_model="calm"))
    with pytest.raises(ValueError, match="needs an emotion mode"):  # moot: counted twice
        evaluate(out, EvalConfig(**quick, emotion_model="peak-drop"))
    # an env the settings cannot build is refused with the env's own message, also when
    # the episodes run in worker processes
    with pytest.raises(ValueError, match="spawn slots; num_agents must not exceed"):
        evaluate(out, EvalConfig(**{**quick, "workers": 1}, num_agents=99), tmp_path / "x")


def test_eval_records_for_report(tmp_path):
    out = tmp_path / "ippo"
    train(TrainConfig(method="ippo-shaped", steps=512, workers=0, seed=4, **SMALL), out)
    payload = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert payload["env_options"]["distance_coef"] == 10.0
    assert payload["config"]["method"] == "ippo-shaped"
    assert payload["config"]["reward"] == "shaped"
    runs = []
    for emotion in ("off", "act"):
        ev = evaluate(out, EvalConfig(episodes=2, emotion=emotion, workers=0,
                                      irrational_fraction=1.0))
        assert ev.path == out / "eval" / f"{emotion}-irr1"  # its own irrational fraction
        rows = ev.read_table("episodes.csv")
        assert sorted(rows["episode"].unique()) == [0, 1]
        assert {"irrational", "mean_emotion", "max_emotion"} <= set(rows.columns)
        assert rows["irrational"].eq(1 if emotion == "act" else 0).all()
        assert ev.config["training"]["reward"] == "shaped"
        runs.append(ev.path)
    table = drive_table(runs)
    assert list(table["Method"]) == ["ippo-shaped", "ippo-shaped"]
    assert list(table["Emotion"]) == ["off", "act"]
    # a table's protocol overrides the training env's, and the eval records what it ran
    ev = evaluate(out, EvalConfig(episodes=1, workers=0, horizon=20, end_factor=3,
                                  num_agents=2, life_cap=25), out / "eval" / "short")
    env = ev.config["env"]
    assert (env["horizon"], env["end_factor"], env["num_agents"]) == (20, 3, 2)
    assert env["life_cap"] == 25
    rows = ev.read_table("episodes.csv")
    assert (rows.end_step - rows.spawn_step).max() <= 25
    assert ev.config["horizon"] == 20 and ev.config["checkpoint"] == "latest"
    table = drive_table([runs[0], ev.path])
    assert list(table["Horizon"]) == ["30", "20"] and list(table["Agents"]) == ["4", "2"]


def test_sampled_evaluation_is_the_default_and_does_not_depend_on_the_workers(tmp_path):
    out = tmp_path / "ippo"
    train(TrainConfig(method="ippo", steps=512, workers=0, seed=4, **SMALL), out)
    opts = dict(episodes=2, trajectory_every=0)
    one = evaluate(out, EvalConfig(workers=0, **opts), tmp_path / "one")
    two = evaluate(out, EvalConfig(workers=2, **opts), tmp_path / "two")
    mean = evaluate(out, EvalConfig(workers=0, deterministic=True, **opts), tmp_path / "mean")
    assert one.config["deterministic"] is False and mean.config["deterministic"] is True
    rows = [r.read_table("episodes.csv").sort_values(["episode", "agent"], ignore_index=True)
            for r in (one, two, mean)]
    # each episode's action noise flows from its env seed, not from the worker that ran it
    pd.testing.assert_frame_equal(rows[0], rows[1])
    # an untrained policy (sigma = 1 before tanh) acts differently at its mean
    assert not np.allclose(rows[0]["return"].to_numpy()[:3], rows[2]["return"].to_numpy()[:3])
    table = drive_table([one.path, mean.path])
    assert list(table["Actions"]) == ["sample", "mean"]


def test_ippo_shaped_is_ippo_with_the_shaped_reward():
    shaped = TrainConfig(method="ippo-shaped", **SMALL)
    assert shaped.algorithm == "ippo" and shaped.reward == "shaped"
    ippo = TrainConfig(method="ippo", **SMALL)
    assert ippo.reward == "default"
    by_setting = TrainConfig(method="ippo", reward="shaped", **SMALL)
    assert env_options_for(by_setting) == env_options_for(shaped)
    assert env_options_for(shaped)["distance_coef"] == REWARDS["shaped"]["distance_coef"]
    assert "distance_coef" not in env_options_for(ippo)
    assert policy_spec(shaped, env_options_for(shaped)) == policy_spec(ippo,
                                                                         env_options_for(ippo))
    with pytest.raises(ValueError, match="ippo-shaped is ippo with the shaped reward"):
        validate(TrainConfig(method="ippo-shaped", reward="default", **SMALL))
    with pytest.raises(ValueError, match="unknown reward setting 'sparse'"):
        validate(TrainConfig(method="copo", reward="sparse", **SMALL))
    # an env entry the config's own fields or reward would overwrite is refused, not ignored
    with pytest.raises(ValueError, match="'respawn_slots' is set by TrainConfig's "
                                         "respawn_slots; set it there"):
        validate(TrainConfig(method="ippo", env={"respawn_slots": "any"}, **SMALL))
    with pytest.raises(ValueError, match="'distance_coef' is set by the reward setting "
                                         "'shaped'"):
        validate(TrainConfig(method="ippo-shaped", env={"distance_coef": 5.0}, **SMALL))
    validate(TrainConfig(method="ippo", env={"distance_coef": 5.0, "lidar_beams": 36},
                         **SMALL))


@pytest.mark.parametrize("args, message", [
    (["drive", "train", "--method", "mappo", "--out", "x"], "unknown method 'mappo'"),
    (["drive", "train", "--scenario", "moon", "--out", "x"], "unknown scenario 'moon'"),
    (["drive", "train", "--steps", "0", "--out", "x"], "--steps must be a positive"),
    (["drive", "eval", "/no/such/run"], "is not a run directory"),
    (["drive", "eval", ".", "--emotion", "angry"], "unknown emotion mode 'angry'"),
    (["drive", "eval", ".", "--horizon", "0"], "--horizon must be a positive"),
    (["drive", "eval", ".", "--end-factor", "-1"], "--end-factor must be a positive"),
    (["drive", "eval", ".", "--emotion-model", "calm"], "unknown emotion model 'calm'"),
    (["drive", "eval", ".", "--life-cap", "0"], "--life-cap must be a positive"),
    (["drive", "train", "--life-cap", "0", "--out", "x"], "--life-cap must be a positive"),
    (["drive", "train", "--horizon", "100", "--end-factor", "2", "--life-cap", "500", "--out",
      "x"], "life_cap 500 exceeds the 100"),
    (["drive", "train", "--mi-marginal", "joint", "--out", "x"], "unknown MI marginal 'joint'"),
])
def test_cli_errors_are_one_line(oih, args, message):
    res = oih(*args)
    assert res.returncode == 2
    assert message in res.stderr and res.stderr.count("\n") == 1, res.stderr


def test_resume_without_checkpoint_is_an_error(oih, tmp_path):
    res = oih("drive", "train", "--resume", "--out", str(tmp_path / "none"))
    assert res.returncode == 2 and "not a run directory" in res.stderr


def test_bench_train_compares_settings_and_names_the_fastest(oih):
    """One run measures each setting (here overlap off and on) and, per method, names the
    setting of the highest training rate."""
    import json

    res = oih("bench", "train", "--scenario", "bottleneck", "--method", "ippo",
              "--workers", "1", "--overlap", "both", "--agents", "4", "--batch", "256",
              "--updates", "3", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert [(r["method"], r["workers"], r["overlap"]) for r in out["rows"]] == [
        ("ippo", 1, False), ("ippo", 1, True)]
    assert all(r["updates_timed"] == 2 for r in out["rows"])
    fastest = max(out["rows"], key=lambda r: r["train_agent_steps_per_s"])
    assert out["best"] == [fastest]


def test_curves_of_other_training_settings_are_other_lines(tmp_path):
    from reports.curves import load_curves
    from reports.records import RunDir

    dirs = []
    for name, extra in (("old", {"batch_size": 2048}),
                        ("new", {"batch_size": 16384, "respawn_slots": "entry"}),
                        ("new-kl", {"batch_size": 16384, "respawn_slots": "entry",
                                    "ppo": {"kl_coef": 0.2}})):
        run = RunDir.create(tmp_path / name, world="drive", command="drive train",
                            config={"scenario": "t-intersection", "method": "ippo", **extra},
                            seed=0)
        run.append_rows("progress.csv", [{"steps": 100, "episode_return": 1.0}])
        dirs.append(run.path)
    # the first run predates the respawn and KL options: any, 0.0
    assert list(load_curves(dirs)["method"]) == [
        "ippo (batch 2048, respawn any, KL 0)", "ippo (batch 16384, respawn entry, KL 0)",
        "ippo (batch 16384, respawn entry, KL 0.2)"]
    assert list(load_curves(dirs[1:2])["method"]) == ["ippo"]  # nothing differs: no suffix


def test_training_curves_figure(tmp_path, monkeypatch):
    """Each method's line is the mean over its seeds on a common step grid (a missing value
    is interpolated within its run), labelled with the seed count; one seed has no band."""
    from matplotlib.figure import Figure

    from reports.curves import load_curves, plot_curves
    from reports.records import RunDir

    dirs = []
    for method, seed in (("ippo", 0), ("ippo", 1), ("nepo", 0)):
        run = RunDir.create(tmp_path / f"{method}{seed}", world="drive", command="drive train",
                            config={"scenario": "t-intersection", "method": method,
                                    "horizon": 100}, seed=seed)
        run.append_rows("progress.csv", [{"steps": 100 * k, "episode_return": k + seed
                                          if k != 2 else float("nan")} for k in range(1, 6)])
        dirs.append(run.path)
    data = load_curves(dirs)
    assert len(data) == 12 and set(data["method"]) == {"ippo", "nepo"}
    drawn = []
    real_savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig",
                        lambda fig, *a, **k: (drawn.append(fig), real_savefig(fig, *a, **k)))
    out = plot_curves(dirs, tmp_path / "curves.png", smooth=1, points=5)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (ax,) = drawn[0].axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert set(lines) == {"ippo (2 seeds)", "nepo (1 seed)"}
    # seeds 0 and 1 give k and k + 1 at step 100 k; step 200 is missing and interpolated
    np.testing.assert_allclose(lines["ippo (2 seeds)"].get_ydata(), [1.5, 2.5, 3.5, 4.5, 5.5])
    np.testing.assert_allclose(lines["nepo (1 seed)"].get_xdata(), [100, 200, 300, 400, 500])
    np.testing.assert_allclose(lines["nepo (1 seed)"].get_ydata(), [1, 2, 3, 4, 5])
    ippo_band, nepo_band = ax.collections
    assert ippo_band.get_paths()[0].vertices[:, 1].max() == pytest.approx(5.5 + 0.5)  # std 0.5
    x, y = nepo_band.get_paths()[0].vertices.T
    np.testing.assert_allclose(y, x / 100)  # one seed: a band of zero width on its line


def test_curves_of_seeds_that_end_apart_go_dotted_where_some_have_ended(tmp_path, monkeypatch):
    """Seeds whose records end at different steps: the solid mean and its band stop where
    the first seed ends; beyond it the mean of the seeds left is dotted, so the mean of
    fewer seeds is not drawn as the same curve (it jumps where a seed drops out)."""
    from matplotlib.figure import Figure

    from reports.curves import plot_curves, seed_band
    from reports.records import RunDir

    dirs = []
    for seed, last in ((0, 3), (1, 5)):  # seed 0 ends at step 300, seed 1 at 500
        run = RunDir.create(tmp_path / f"s{seed}", world="drive", command="drive train",
                            config={"scenario": "t-intersection", "method": "ippo"},
                            seed=seed)
        run.append_rows("progress.csv", [{"steps": 100 * k, "episode_return": 10 * seed + k}
                                         for k in range(1, last + 1)])
        dirs.append(run.path)
    drawn = []
    real_savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig",
                        lambda fig, *a, **k: (drawn.append(fig), real_savefig(fig, *a, **k)))
    plot_curves(dirs, tmp_path / "curves.png", smooth=1, points=5)
    (ax,) = drawn[0].axes
    solid, dotted = ax.get_lines()
    assert solid.get_label() == "ippo (2 seeds)" and dotted.get_linestyle() == ":"
    np.testing.assert_allclose(solid.get_xdata(), [100, 200, 300, 400, 500])
    # both seeds to step 300 (means 6, 7, 8), then seed 1 alone (14, 15), joined at 300
    np.testing.assert_allclose(solid.get_ydata(), [6, 7, 8, np.nan, np.nan])
    np.testing.assert_allclose(dotted.get_ydata(), [np.nan, np.nan, 8, 14, 15])
    (band,) = ax.collections
    assert band.get_paths()[0].vertices[:, 0].max() == 300  # no band past the first end
    mean, std, every = seed_band(np.array([[1.0, 2.0, np.nan], [3.0, np.nan, np.nan]]))
    np.testing.assert_allclose(mean, [2, 2, np.nan])
    np.testing.assert_allclose(std, [1, 0, np.nan])
    assert every.tolist() == [True, False, False]


def test_same_seed_same_records(tmp_path):
    cfg = TrainConfig(method="copo", steps=1024, workers=0, seed=7, **SMALL)
    a, b = train(cfg, tmp_path / "a"), train(cfg, tmp_path / "b")
    cols = ["steps", "agent_return", "policy_loss", "value_loss", "lcf_mean"]
    pd.testing.assert_frame_equal(_progress(a.path)[cols], _progress(b.path)[cols])
    pd.testing.assert_frame_equal(pd.read_csv(a.path / "episodes.csv"),
                                  pd.read_csv(b.path / "episodes.csv"))


def _fixed_throttle(payload, throttle: float) -> dict:
    """The checkpoint with an actor whose action is (throttle, 0) everywhere: the mean,
    with a spread of e^-5, so that sampled actions are the mean too."""
    model = {k: v.clone() for k, v in payload["model"].items()}
    model["log_std"].fill_(-5.0)
    last = max(int(k.split(".")[1]) for k in model if k.startswith("actor."))
    model[f"actor.{last}.weight"].zero_()
    model[f"actor.{last}.bias"].copy_(torch.tensor([math.atanh(throttle), 0.0]))
    return {**payload, "model": model}


def test_best_checkpoint_is_picked_by_a_validation_run(tmp_path):
    """Snapshots that brake for ever (success 0) against one that drives on: --checkpoint
    best evaluates the driving one, whatever its place, records every candidate's
    validation success in validation.csv, and says what picked it."""
    out = tmp_path / "run"
    train(TrainConfig(method="ippo", steps=1536, workers=0, seed=0, snapshot_every=1,
                      **SMALL), out)
    snaps = sorted((out / "checkpoints" / "snapshots").glob("update-*.pt"))
    latest_path = out / "checkpoints" / "latest.pt"
    latest = load_checkpoint(latest_path)
    assert [load_checkpoint(p)["counters"]["update"] for p in snaps] == [1, 2, 3]
    for path, throttle in zip(snaps[:2], (-0.9, 0.6), strict=True):
        save_checkpoint(path, _fixed_throttle(load_checkpoint(path), throttle))
    save_checkpoint(latest_path, _fixed_throttle(latest, -0.9))
    ev = evaluate(out, EvalConfig(episodes=1, workers=0, checkpoint="best", horizon=20,
                                  end_factor=12, validation_episodes=1))
    val = ev.read_table("validation.csv")
    # the snapshot of latest.pt's update is latest.pt itself: three candidates
    assert list(val["checkpoint"]) == ["snapshots/update-000001.pt",
                                       "snapshots/update-000002.pt", "latest.pt"]
    assert list(val["success_rate"] > 0) == [False, True, False]
    assert list(val["chosen"]) == [False, True, False]
    assert ev.config["checkpoint"] == "best" and ev.config["checkpoint_update"] == 2
    assert "validation" in ev.config["checkpoint_basis"]
    assert default_out(out, EvalConfig(checkpoint="best")) == out / "eval" / "off-best"
    # an evaluation under another protocol gets its own folder, whatever it overrides
    assert default_out(out, EvalConfig()) == out / "eval" / "off"
    assert default_out(out, EvalConfig(emotion="act", horizon=1000, end_factor=5,
                                       num_agents=20, irrational_fraction=0.3,
                                       respawn_slots="any", delay_done=25,
                                       emotion_model="stall", deterministic=True)) == \
        out / "eval" / "act-h1000-ef5-n20-irr0.3-any-delay25-stall-mean"
