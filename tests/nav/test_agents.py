"""The navigation agents: every method end to end on a tiny cached world, the
parts that make each method what it is, resume, determinism and CLI errors."""

import contextlib
import json

import numpy as np
import pandas as pd
import pytest
import torch

from algos.checkpoint import load_checkpoint
from algos.nav.config import A3CParams, NavEvalConfig, NavTrainConfig, parse_budget
from algos.nav.episode import act_episode, replay_loss, run_episode
from algos.nav.eval import load_run_model
from algos.nav.model import METHODS, NavNet
from algos.nav.train import train

RES = 32  # the resolution of the `world` cache (tests/nav/conftest.py)


def tiny(world, method, **kw) -> NavTrainConfig:
    options = dict(method=method, budget="24episodes", workers=0, rooms=("bathroom",),
                   scenes=(1,), val_scenes=(21,), val_every=12, val_episodes=2, log_every=6,
                   checkpoint_every=12, resolution=RES, cache_dir=world["cache"],
                   prior=world["prior"])
    return NavTrainConfig(**{**options, **kw})


@pytest.mark.parametrize("method", METHODS)
def test_every_method_trains_checkpoints_and_evaluates(world, tmp_path, method):
    run = train(tiny(world, method), tmp_path / method)
    assert run.status == "complete"
    prog = pd.read_csv(tmp_path / method / "progress.csv")
    assert list(prog.episodes) == [6, 12, 18, 24]
    assert (prog.frames.diff().dropna() > 0).all()
    assert prog.val_sr.notna().sum() == 2  # validated at 12 and 24 episodes
    if method != "random":
        losses = prog[["policy_loss", "value_loss", "entropy"]].dropna()
        assert len(losses) and np.isfinite(losses.to_numpy()).all()
        assert (prog.entropy.dropna() <= np.log(6) + 1e-6).all()
    for name in ("latest", "best"):
        assert (tmp_path / method / "checkpoints" / f"{name}.pt").is_file()
    # checkpoint round trip: the evaluation model is the trained one
    payload = load_checkpoint(tmp_path / method / "checkpoints" / "latest.pt")
    assert payload["counters"]["episodes"] == 24
    model, cfg, _ = load_run_model(tmp_path / method, "latest")
    if method == "random":
        assert model is None
    else:
        for k, v in model.state_dict().items():
            assert torch.equal(v, payload["model"][k]), k
    from algos.nav.eval import evaluate

    ev = evaluate(tmp_path / method, NavEvalConfig(split="test", episodes=3, scenes=(26,)))
    df = ev.read_table("episodes.csv")
    assert len(df) == 3 and set(df.room_type) == {"bathroom"}
    assert {"episode", "room_type", "scene", "target", "success", "steps", "shortest_path",
            "spl", "return"} <= set(df.columns)
    assert (df.scene == 26).all() and ev.config["method"] == method


class FakeEnv:
    """A corridor: MoveAhead (0) advances, Stop (5) at the end succeeds. Features encode the
    position, so the episode is fully controlled by the actions."""

    def __init__(self, length=4, max_steps=50):
        self.length, self.max_steps = length, max_steps

    def _obs(self):
        f = np.zeros(512, np.float32)
        f[self.pos] = 1.0
        return {"features": f, "target": 3}

    def _info(self, success):
        return {"success": success, "shortest_path": self.length + 1, "room_type": "bathroom",
                "scene": 1, "target": "sink"}

    def reset(self):
        self.pos, self.t = 0, 0
        return self._obs(), self._info(False)

    def step(self, a):
        self.t += 1
        if a == 5:
            return self._obs(), 5.0 if self.pos == self.length else -0.01, True, False, \
                self._info(self.pos == self.length)
        self.pos = min(self.pos + (a == 0), self.length)
        return self._obs(), -0.01, False, self.t >= self.max_steps, self._info(False)


def _scripted(model, actions):
    """Make the model's actor pick `actions` in order (logits dominated by a bias)."""
    it = iter(actions)
    real = model._act

    def act(h, subgoal=None):
        out = real(h, subgoal)
        bias = torch.full_like(out, -1e4)
        bias[:, next(it)] = 0.0
        return out + bias

    model._act = act
    return model


@contextlib.contextmanager
def default_dtype(dtype):
    old = torch.get_default_dtype()
    torch.set_default_dtype(dtype)
    try:
        yield
    finally:
        torch.set_default_dtype(old)


def test_savn_adapts_its_acting_parameters_and_the_meta_gradient_reaches_everything(
        monkeypatch, assert_gradient_matches_central_differences):
    """The episode's A3C loss after three second-order inner steps: its gradient to the
    learned loss (the meta-gradient), the LSTM and the critic equals the central difference
    of the same scripted episode's loss. float64 (the corridor's 0/1 features are exact in
    it), h = 1e-4: errors ≤ 1e-10 on derivatives of 4e-5 to 0.8, so rel 1e-5 with abs 1e-9
    has ≥ 10× margin; a first-order (cut) inner step gives the learned loss no gradient."""
    from algos.nav import episode

    monkeypatch.setattr(episode, "_feat", lambda obs: torch.from_numpy(
        np.asarray(obs["features"], np.float64)).unsqueeze(0))
    with default_dtype(torch.float64):
        torch.manual_seed(0)
        model = NavNet("savn")
        hp = A3CParams()

        def play():  # the same 21 scripted actions whatever the parameters
            model.__dict__.pop("_act", None)
            _scripted(model, [0] * 20 + [5])
            env = FakeEnv(length=20)
            obs, info = env.reset()
            return run_episode(model, env, obs, info, torch.Generator().manual_seed(0), hp,
                               train=True)

        ep = play()
        assert ep.success and ep.steps == 21 and ep.inner_steps == 3  # after steps 6, 12, 18
        ep.loss.backward()
        params = dict(model.named_parameters())
        assert_gradient_matches_central_differences(
            lambda: play().loss, params,
            [("learned_loss.convs.0.weight", (3, 5, 1)), ("learned_loss.convs.1.bias", (0,)),
             ("lstm.weight_hh_l0", (7, 11)), ("critic.weight", (0, 9))],
            1e-4, floor=1e-5, rel=1e-5, abs_tol=1e-9)
        # at test time the adaptation changes the parameters used for acting
        from algos.nav.savn import inner_step

        model.__dict__.pop("_act")
        adapted = [n for n in params if not n.startswith(("critic", "learned_loss"))]
        hs = torch.randn(6, 512)
        ps = torch.softmax(torch.func.functional_call(model, params, (hs,), {"part": "act"}), 1)
        new = inner_step(model.learned_loss(hs, ps), params, adapted, 1e-1, create_graph=False)
        assert not torch.equal(new["actor.weight"], params["actor.weight"])
        assert new["critic.weight"] is params["critic.weight"]


def test_foresi_fills_its_buffer_on_success_only_and_its_noise_follows_eq_5_7():
    from algos.nav.foresi import noise_variance

    model = NavNet("foresi")
    hp = A3CParams()
    rng = torch.Generator().manual_seed(0)
    env = FakeEnv(length=3)
    for actions, success in (([0, 0, 0, 5], True), ([0, 5], False)):
        obs, info = env.reset()
        _scripted(model, actions)
        with torch.no_grad():
            rec = act_episode(model, env, obs, info, rng, sigma2=0.0)
        model.__dict__.pop("_act")
        loss, _ = replay_loss(model, [rec], hp)
        assert rec.episode.success is success and torch.isfinite(loss)
        if success:
            s0, g, sub = rec.episode.subgoal
            assert s0.shape == g.shape == sub.shape == (512,)
        else:
            assert rec.episode.subgoal is None
    _, alphas = model.attention.forward_all(torch.randn(7, 512))
    assert torch.allclose(alphas.sum(1), torch.ones(7))
    assert [noise_variance(r) for r in (0.0, 0.5, 0.9, 1.0)] == pytest.approx([0.9, 0.4, 0, 0])


def test_replayed_rollout_matches_stepping_and_sums_episode_losses():
    model = NavNet("a3c")
    hp = A3CParams()
    env = FakeEnv(length=2, max_steps=7)
    rng = torch.Generator().manual_seed(1)
    recs = []
    for _ in range(3):
        obs, info = env.reset()
        with torch.no_grad():
            recs.append(act_episode(model, env, obs, info, rng))
    together, _ = replay_loss(model, recs, hp)
    alone = sum(replay_loss(model, [r], hp)[0] for r in recs)
    assert torch.allclose(together, alone, rtol=1e-4, atol=1e-5)
    # replayed hidden states equal stepping the cell
    r = recs[0]
    h, c = model.initial_state()
    for f, p in zip(r.feats, r.prev, strict=True):
        h, c = model(f, r.target, torch.tensor([p]), h, c, part="encode")
    H = model.replay(torch.cat(r.feats), r.target.expand(len(r.feats)), torch.tensor(r.prev))
    assert torch.allclose(H[-1, 0], h[0], atol=1e-5)


def test_same_seed_same_progress_and_resume_continues(world, tmp_path):
    a = train(tiny(world, "a3c", val_every=0), tmp_path / "a")
    b = train(tiny(world, "a3c", val_every=0), tmp_path / "b")
    cols = ["episodes", "frames", "sr", "spl", "return", "policy_loss", "value_loss"]
    pa, pb = pd.read_csv(a.path / "progress.csv"), pd.read_csv(b.path / "progress.csv")
    pd.testing.assert_frame_equal(pa[cols], pb[cols])
    cfg = tiny(world, "a3c", val_every=0, budget="36episodes")
    r = train(cfg, tmp_path / "a", resume=True)
    prog = pd.read_csv(r.path / "progress.csv")
    assert list(prog.episodes) == [6, 12, 18, 24, 30, 36]
    assert json.loads((r.path / "run.json").read_text())["status"] == "complete"
    assert load_checkpoint(r.path / "checkpoints" / "latest.pt")["counters"]["episodes"] == 36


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
    for args, msg in ((["--method", "dqn"], "unknown method"),
                      (["--budget", "7 parsecs"], "budget"),
                      (["--rooms", "garage"], "garage"),
                      (["--cache-dir", str(tmp_path / "none")], "cache")):
        res = oih("nav", "train", "--out", str(out), *args)
        assert res.returncode != 0 and res.stderr.startswith("error:"), res.stderr
        assert msg in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert not out.exists()
    res = oih("nav", "eval", str(tmp_path / "missing"))
    assert res.returncode != 0 and res.stderr.startswith("error:")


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
    assert (table.mean_error >= 0).all() and set(table.method) == {"gve"}
    with pytest.raises(ValueError, match="no critic"):
        value_error(train(tiny(world, "random", val_every=0), tmp_path / "r").path, 2,
                    "latest", scenes=(26,))


@pytest.mark.slow
def test_a3c_learns_to_find_the_sink_well_above_random(tmp_path_factory):
    """Learning regression (fixed seed, one process, about 3-5 minutes): A3C on bathroom 1,
    target sink, success within 1.5 m, with an encoder trained on 40 views of every training
    scene for 2 epochs. Measured on this machine: A3C 83 % / 82 % SR (seeds 0 / 1) against
    random 1 % on the same 100 training episodes after 3000 episodes; the test asks for 30
    points above random. Far starts, the rule those figures were measured with: under
    uniform starts (seed 0) A3C reached 47 % against random's 23 %."""
    from algos.nav.eval import evaluate_model
    from navsim.cache import build, settings_for
    from navsim.perception import PerceptionConfig, train_encoder

    root = tmp_path_factory.mktemp("learn")
    enc = root / "encoder.pt"
    train_encoder(PerceptionConfig(views_per_scene=40, val_views_per_scene=5, epochs=2,
                                   val_scenes=(21,)), enc)
    build(root / "cache", settings_for(128, str(enc)),
          [("bathroom", 1)], images=False, encoder_path=str(enc), workers=1)
    cfg = NavTrainConfig(method="a3c", seed=0, budget="3000episodes", workers=0,
                         rooms=("bathroom",), scenes=(1,), targets=("sink",), setup=2,
                         start_rule="far", val_every=0, log_every=500, checkpoint_every=3000,
                         cache_dir=str(root / "cache"))
    run = train(cfg, root / "run")
    model, tcfg, _ = load_run_model(run.path, "latest")
    sr = {}
    for name, m in (("a3c", model), ("random", None)):
        rows = evaluate_model(m, tcfg.env_options("train"), 100, seed=0, hp=tcfg.hp)
        assert len(rows) == 100
        sr[name] = 100 * np.mean([r["success"] for r in rows])
    assert sr["a3c"] >= sr["random"] + 30, sr
