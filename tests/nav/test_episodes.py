"""Episode starts: SAVN's uniform rule (any state of the scene's graph, horizon 0°) and the
earlier far rule, their fixed val/test lists, and the rule's record in run directories."""

import hashlib
import json

import numpy as np
import pytest
from scipy import stats

import navsim
from navsim import truth
from navsim.catalog import ROOM_TYPES, TARGETS
from navsim.env import NavConfig
from navsim.episodes import (
    EVAL_EPISODES_PER_ROOM,
    START_RULES,
    fixed_episodes,
    sample_episode,
)
from navsim.generator import generate_scene
from navsim.grid import N_YAW, STOP, NavGrid

SCENE = ("bathroom", 21)  # a val scene whose targets' success states are a few % of starts
DRAWS = 20_000


def start_states(room, index):
    """Every state a start may take: each lattice point × 8 yaws, horizon 0° (SAVN)."""
    cells = len(generate_scene(room, index).grid().cells)
    return np.array([NavGrid.state(c, y, 0) for c in range(cells) for y in range(N_YAW)])


def success_share(room, index, target, distance=1.0):
    """The fraction of start states where Stop succeeds, from the scene's state graph."""
    goal = set(truth.scene_success(room, index, distance)[target].tolist())
    return float(np.mean([s in goal for s in start_states(room, index)]))


def draws(rule, target, n=DRAWS, seed=0):
    rng = np.random.default_rng(seed)
    room, index = SCENE
    return [sample_episode(rng, (room,), (index,), {room: (target,)}, 1.0, rule)
            for _ in range(n)]


def test_uniform_starts_succeed_as_often_as_the_state_graph_says():
    room, index = SCENE
    shares = {t: success_share(room, index, t) for t in TARGETS[room]}
    target = max(shares, key=shares.get)
    p = shares[target]
    assert 0.02 < p < 0.5, shares  # a share a sample of DRAWS can measure
    dist = truth.distances(room, index, target, 1.0)
    eps = draws("uniform", target)
    hits = sum(dist[e.start_state] == 0 for e in eps)
    # the binomial count of successes at the start: within 4 standard deviations
    assert abs(hits - DRAWS * p) < 4 * np.sqrt(DRAWS * p * (1 - p)), (hits, DRAWS * p)
    # and the starts are uniform over every (point, yaw): no state left out or favoured
    counts = np.bincount([e.start_state // 2 for e in eps], minlength=len(start_states(*SCENE)))
    assert (counts > 0).all()
    assert stats.chisquare(counts).pvalue > 1e-3
    assert {e.start_state % 2 for e in eps} == {0}  # horizon 0°, as SAVN's starts


def test_far_starts_never_succeed_and_leave_out_the_states_near_the_target():
    room, index = SCENE
    target = "sink"
    dist = truth.distances(room, index, target, 1.0)
    eps = draws("far", target, n=4000)
    assert min(dist[e.start_state] for e in eps) >= 1
    cells = {e.cell for e in eps}
    assert len(cells) < len(generate_scene(room, index).grid().cells)


@pytest.mark.parametrize("split", ["val", "test"])
def test_fixed_lists_reach_every_target_and_hold_the_expected_successes(split):
    """L* is finite for every episode of both rules; under `far` no start succeeds, under
    `uniform` the count of starts that do matches the sum of their scenes' shares."""
    for room in ROOM_TYPES:
        hits, expected, var = 0, 0.0, 0.0
        for rule in START_RULES:
            for ep in fixed_episodes(split, room, 1.0, rule):
                d = truth.distances(room, ep.scene, ep.target, 1.0)[ep.start_state]
                assert d >= (1 if rule == "far" else 0), (rule, ep)
                if rule == "uniform":
                    p = _share(room, ep.scene, ep.target)
                    hits, expected, var = hits + (d == 0), expected + p, var + p * (1 - p)
        assert abs(hits - expected) < 4 * np.sqrt(var) + 1, (room, hits, expected)


_shares: dict = {}


def _share(room, index, target):
    key = (room, index, target)
    if key not in _shares:
        _shares[key] = success_share(room, index, target)
    return _shares[key]


def _digest(rule):
    h = hashlib.sha1()
    for split in ("val", "test"):
        for room in ROOM_TYPES:
            for distance in (1.0, 1.5):
                for e in fixed_episodes(split, room, distance, rule):
                    h.update(json.dumps(e.to_dict(), sort_keys=True).encode())
    return h.hexdigest()[:16]


def test_fixed_lists_are_pinned_and_differ_between_the_rules():
    fixed_episodes.cache_clear()
    # the same lists on every machine and in every version: recorded runs stay comparable.
    # The far lists are the ones every start had before the rule existed.
    assert _digest("uniform") == "e18e75f863aa36a2"
    assert _digest("far") == "f0956355df921d6c"
    for room in ROOM_TYPES:
        u, f = fixed_episodes("val", room, 1.0, "uniform"), fixed_episodes("val", room, 1.0, "far")
        assert len(u) == len(f) == EVAL_EPISODES_PER_ROOM
        assert {e.scene for e in u} == set(navsim.SPLITS["val"])
        same = sum(a == b for a, b in zip(u, f, strict=True))
        assert same < 5, (room, same)
    assert fixed_episodes("val", "kitchen", 1.0) == fixed_episodes("val", "kitchen", 1.0,
                                                                   "uniform")


def test_env_follows_its_start_rule():
    near = 0
    for rule in START_RULES:
        env = navsim.ObjectNavEnv(split="train", rooms="bathroom", scenes=(1,), resolution=16,
                                  start_rule=rule)
        want = set(fixed_episodes("val", "bathroom", 1.0, rule))
        val = navsim.ObjectNavEnv(split="val", rooms="bathroom", resolution=16, start_rule=rule)
        assert set(val.eval_episodes) == want
        val.close()
        for seed in range(300):
            _, info = env.reset(seed=seed)
            assert info["shortest_path"] >= (2 if rule == "far" else 1)
            near += rule == "uniform" and info["shortest_path"] == 1
        env.close()
    assert near > 0  # some uniform starts already succeed: L* = 1, just Stop
    with pytest.raises(ValueError, match="unknown start rule 'near'; valid choices: uniform"):
        NavConfig(start_rule="near")


def test_a_start_that_succeeds_scores_spl_one_for_stop_alone():
    room, index = SCENE
    env = navsim.ObjectNavEnv(split="val", rooms=room, scenes=(index,), resolution=16)
    starts = [i for i, e in enumerate(env.eval_episodes)
              if truth.distances(room, e.scene, e.target, 1.0)[e.start_state] == 0]
    assert starts, "the uniform val list of bathroom 21 holds starts that already succeed"
    from navsim.rollout import spl

    _, info = env.reset(options={"episode": starts[0]})
    assert info["shortest_path"] == 1 and env.oracle_action() == STOP
    _, r, term, _, info = env.step(STOP)
    assert term and info["success"] and r == 5.0
    assert spl(info["success"], info["shortest_path"], info["steps"]) == 1.0
    env.close()


def test_rollout_run_json_records_the_rule(oih_inprocess, tmp_path):
    import pandas as pd

    for rule in START_RULES:
        out = tmp_path / rule
        code, _, err = oih_inprocess("nav", "rollout", "--policy", "oracle", "--split", "test",
                                     "--rooms", "bathroom", "--episodes", "4", "--resolution",
                                     "16", "--start-rule", rule, "--out", out)
        assert code == 0, err
        meta = json.loads((out / "run.json").read_text())
        assert meta["config"]["env"]["start_rule"] == rule
        starts = pd.read_csv(out / "episodes.csv").start_state.tolist()
        assert starts == [e.start_state for e in fixed_episodes("test", "bathroom", 1.0,
                                                                rule)[:4]]
    code, _, err = oih_inprocess("nav", "rollout", "--start-rule", "near", "--out",
                                 tmp_path / "x")
    assert code == 2 and "unknown start rule 'near'" in err and not (tmp_path / "x").exists()


def test_train_and_eval_record_the_rule_and_resume_keeps_it(world, tmp_path):
    from algos.nav.config import NavEvalConfig, NavTrainConfig
    from algos.nav.eval import evaluate, load_run_model
    from algos.nav.train import train
    from reports.records import RunDirError

    cfg = NavTrainConfig(method="random", budget="6episodes", workers=0, rooms=("bathroom",),
                         scenes=(1,), val_every=0, log_every=3, checkpoint_every=3,
                         resolution=32, cache_dir=world["cache"], start_rule="far")
    run = train(cfg, tmp_path / "far")
    assert json.loads((run.path / "run.json").read_text())["config"]["start_rule"] == "far"
    test26 = [e.start_state for e in fixed_episodes("test", "bathroom", 1.0, "far")
              if e.scene == 26]
    for asked, used in ((None, "far"), ("uniform", "uniform")):
        ev = evaluate(run.path, NavEvalConfig(split="test", episodes=3, scenes=(26,),
                                              start_rule=asked), tmp_path / f"eval-{used}")
        assert ev.config["env"]["start_rule"] == used
        want = [e.start_state for e in fixed_episodes("test", "bathroom", 1.0, used)
                if e.scene == 26][:3]
        assert ev.read_table("episodes.csv").start_state.tolist() == want
    assert want != test26[:3]
    import dataclasses

    with pytest.raises(RunDirError, match="start_rule 'far', not 'uniform'"):
        train(dataclasses.replace(cfg, budget="9episodes", start_rule="uniform"), run.path,
              resume=True)
    # a run.json from before the rule was recorded: its starts were far
    meta = json.loads((run.path / "run.json").read_text())
    del meta["config"]["start_rule"]
    (run.path / "run.json").write_text(json.dumps(meta))
    assert load_run_model(run.path, "latest")[1].start_rule == "far"


def test_the_batched_trainers_envs_start_by_the_rule(world):
    """The envs `oih nav train` steps (`RankActor`'s `VecNavEnv`) draw their starts by the
    run's rule: Stop at once ends every episode on its start, which succeeds (L* = 1) for
    some uniform starts and for no far start."""
    from algos.nav.config import NavTrainConfig
    from algos.nav.train import RankActor, RankSpec

    near = {}
    for rule in START_RULES:
        cfg = NavTrainConfig(method="random", workers=0, envs=16, rooms=("bathroom",),
                             scenes=(1,), resolution=32, cache_dir=world["cache"],
                             start_rule=rule)
        actor = RankActor(RankSpec(cfg, 0, 0), None)
        try:
            ends = [e for _ in range(20)
                    for e in actor.vec.step(np.full(cfg.envs, STOP))[2]]
        finally:
            actor.close()
        assert len(ends) == 20 * cfg.envs and all(e.steps == 1 for e in ends)
        assert all(e.info["success"] == (e.info["shortest_path"] == 1) for e in ends)
        near[rule] = sum(e.info["success"] for e in ends)
    assert near["far"] == 0 and near["uniform"] > 0, near
