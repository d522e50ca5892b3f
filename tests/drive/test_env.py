"""The driving env: PettingZoo conformance, determinism, staged crashes, outcomes, emotion."""

import re
import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import sumo_nets
import sumo_nets.env as env_module
from sumo_nets import make_env
from sumo_nets.observe import EGO_FEATURES, obs_size
from sumo_nets.scenarios import SCENARIOS


def staged(env_factory, scenario, **kw):
    """An env with no agents of its own, for placing agents by hand."""
    env = env_factory(scenario, respawn=False, **kw)
    env.reset(seed=0, options={"initial_agents": 0})
    return env


def ended(infos):
    """The episode records of the agents that ended in a step, in infos order."""
    return [i["record"] for i in infos.values() if "record" in i]


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("emotion", ["off", "both"])
def test_parallel_api(env_factory, scenario, emotion):
    env = env_factory(scenario, horizon=40, num_agents=6, emotion=emotion,
                      irrational_fraction=1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=400)
    # dict keys must match the live agents exactly; the only tolerated warning is that
    # unused ids of the bounded pool are never terminated
    bad = [str(w.message) for w in caught if "Live agent" in str(w.message)
           or "dead last turn" in str(w.message)]
    assert not bad


def test_observation_table_matches_layout(env_factory):
    env = env_factory("t-intersection", num_agents=3, horizon=20)
    obs, _ = env.reset(seed=0)
    k, beams = env.cfg.num_neighbours, env.cfg.lidar_beams
    assert env.observation_space("agent0").shape == (obs_size(beams, k),)
    assert len(EGO_FEATURES) == 14 and obs_size(72, 4) == 14 + 72 + 20 + 1
    for o in obs.values():
        assert o.dtype == np.float32 and env.observation_space("agent0").contains(o)
    # the docstring table documents every ego feature row and the default sizes
    doc = env_module.__doc__
    assert re.search(r"B beams \(72\)", doc) and re.search(r"K \(4\) nearest", doc)
    table_rows = [ln for ln in doc.splitlines() if ln.startswith("| ") and "slice" not in ln]
    assert sum(int(r.split("|")[2]) for r in table_rows[:9]) == len(EGO_FEATURES)


def _drive(env, steps, seed=1):
    """Reset, then `steps` decisions of gentle forward driving; yields (agents that acted,
    obs, rewards, terminations, truncations, infos) of each step."""
    env.reset(seed=seed)
    for _ in range(steps):
        if not env.agents:
            return
        acted = list(env.agents)
        out = env.step({a: np.array([0.4, 0.0]) for a in acted})
        yield (acted, *out)


def test_central_nbr_sa_is_the_neighbour_slots_sa(env_factory):
    """The K neighbour slots' SA comes in infos (critic only), not in the observation."""
    plain = env_factory("bottleneck", num_agents=8, horizon=40)
    plain_obs = [obs for _, obs, *_ in _drive(plain, 30)]
    plain.close()
    env = env_factory("bottleneck", num_agents=8, horizon=40, central="nbr_sa")
    n_ego, beams = len(EGO_FEATURES), env.cfg.lidar_beams
    present = [n_ego + beams + 5 * k + 4 for k in range(4)]
    nonzero = 0
    for t, (_, obs, _, _, _, info) in enumerate(_drive(env, 30)):
        sa = {np.float32(i["sa"]) for i in info.values()}
        for a, o in obs.items():
            np.testing.assert_array_equal(o, plain_obs[t][a])  # the observation is unchanged
            c = info[a]["central"]
            assert c.dtype == np.float32 and c.shape == (4,)
            assert (c[o[present] == 0] == 0).all()  # an empty slot reads 0
            assert set(c[c != 0].tolist()) <= sa  # the others are agents' SA
            nonzero += int((c != 0).sum())
    assert nonzero > 0


def test_central_nbr_mean_is_the_neighbourhood_mean(env_factory):
    env = env_factory("t-intersection", num_agents=10, horizon=40, central="nbr_mean")
    d = env.observation_space("agent0").shape[0]
    counts = []
    for _, obs, _, _, _, info in _drive(env, 25):
        for a in obs:
            nb = [obs[j] for j in info[a]["neighbours"] if j in obs]
            want = np.zeros(d + 1, np.float32)
            if nb:
                want[:d] = np.mean(nb, axis=0)
                want[d] = len(nb) / 10.0
            np.testing.assert_array_equal(info[a]["central"], want)
            counts.append(len(nb))
    assert max(counts) >= 2


def test_neighbour_reward_is_the_mean_over_neighbours_that_acted(env_factory):
    env = env_factory("t-intersection", num_agents=10, horizon=40)
    with_nbrs = 0
    for acted, _, rew, _, _, info in _drive(env, 25):
        for a in info:
            nb = [rew[j] for j in info[a]["neighbours"] if j in acted]
            assert info[a]["neighbour_reward"] == pytest.approx(
                sum(nb) / len(nb) if nb else 0.0, abs=0)
            with_nbrs += bool(nb)
    assert with_nbrs > 0


def test_record_comes_in_infos_on_the_step_an_agent_ends(env_factory):
    env = env_factory("t-intersection", num_agents=8, horizon=30, end_factor=2,
                      emotion="both", irrational_fraction=0.5)
    returns, seen, records = {}, set(), []
    for _acted, _, rew, term, trunc, info in _drive(env, 10_000):
        seen |= set(info)
        for a, i in info.items():
            returns[a] = returns.get(a, 0.0) + rew[a]
            if term[a] or trunc[a]:
                r = i["record"]
                assert r["agent"] == a and r["outcome"] == i["outcome"]
                assert r["outcome"] in (("timeout",) if trunc[a] else
                                        ("success", "crash", "off_route"))
                assert r["return"] == pytest.approx(returns[a], abs=1e-5)
                assert r["irrational"] == int(i["irrational"])
                records.append(r)
            else:
                assert "record" not in i and i["outcome"] is None
    assert env.agents == []
    assert sorted(r["agent"] for r in records) == sorted(seen)  # every agent, once
    assert {"success", "timeout"} & {r["outcome"] for r in records}


def _random_run(seed, steps=300, **kw):
    env = make_env("t-intersection", num_agents=8, horizon=200, emotion="both",
                   irrational_fraction=0.5, background_vehicles=2, **kw)
    act_rng = np.random.default_rng(123)
    trace, records, t = [], [], 0
    try:
        obs, _ = env.reset(seed=seed)
        trace.append(sorted((a, o.tobytes()) for a, o in obs.items()))
        for _ in range(steps):
            if not env.agents:
                break
            actions = {a: act_rng.uniform(-1, 1, 2) * [1.0, 0.3] + [0.4, 0.0]
                       for a in sorted(env.agents)}
            obs, rew, term, trunc, info = env.step(actions)
            t += 1
            records += ended(info)
            trace.append((sorted((a, o.tobytes()) for a, o in obs.items()),
                          sorted(rew.items()), sorted(term.items()),
                          sorted((a, i["outcome"]) for a, i in info.items())))
        return trace, records, t
    finally:
        env.close()


def test_same_seed_same_trajectory_over_300_steps():
    a, fin_a, t_a = _random_run(seed=7)
    b, fin_b, t_b = _random_run(seed=7)
    assert t_a == t_b >= 300
    assert a == b
    assert fin_a == fin_b and len(fin_a) > 5
    c, _, _ = _random_run(seed=8)
    assert c != a


def test_staged_rear_end_crash_both_vehicles(env_factory):
    env = staged(env_factory, "bottleneck")
    front = env.add_agent("we_in", "we_out", lane=1, pos=60.0, speed=5.0)
    rear = env.add_agent("we_in", "we_out", lane=1, pos=40.0, speed=0.0)
    env.step({})
    assert set(env.agents) == {front, rear}
    for _ in range(200):
        _, rew, term, _, info = env.step({front: np.array([-1.0, 0.0]),
                                          rear: np.array([1.0, 0.0])})
        if any(term.values()):
            break
    assert term == {front: True, rear: True}
    assert info[front]["outcome"] == info[rear]["outcome"] == "crash"
    assert info[front]["crash_with"] == rear and info[rear]["crash_with"] == front
    assert rew[front] == rew[rear] == -env.cfg.crash_penalty
    kinds = {r["agent"]: r["crash_kind"] for r in ended(info)}
    assert kinds == {front: "collision", rear: "collision"}
    assert env.agents == []


def test_staged_junction_crash_both_vehicles(env_factory):
    env = staged(env_factory, "t-intersection")
    main = env.add_agent("w_in", "e_out", lane=0, pos=100.0, speed=10.0)
    minor = env.add_agent("s_in", "w_out", lane=1, pos=96.0, speed=10.0)
    env.step({})
    records = []
    while env.agents:
        records += ended(env.step({a: np.zeros(2) for a in env.agents})[4])
    rec = {r["agent"]: r for r in records}
    assert rec[main]["outcome"] == rec[minor]["outcome"] == "crash"
    assert rec[main]["crash_kind"] == rec[minor]["crash_kind"] == "junction"
    assert {rec[main]["crash_with"], rec[minor]["crash_with"]} == {main, minor}


def test_same_movement_without_conflict_succeeds(env_factory):
    env = staged(env_factory, "t-intersection")
    main = env.add_agent("w_in", "e_out", lane=0, pos=100.0, speed=10.0)
    minor = env.add_agent("s_in", "w_out", lane=1, pos=120.0, speed=10.0)
    env.step({})
    total = {main: 0.0, minor: 0.0}
    records = []
    while env.agents:
        _, rew, _, _, info = env.step({a: np.zeros(2) for a in env.agents})
        records += ended(info)
        for a, r in rew.items():
            total[a] += r
    rec = {r["agent"]: r for r in records}
    assert rec[main]["outcome"] == rec[minor]["outcome"] == "success"
    # eq. 6.7: +10 on success, about one reward unit per metre on route, plus the speed term
    assert rec[main]["return"] == pytest.approx(total[main])
    assert 10 + 0.9 * rec[main]["distance_m"] < total[main] < 10 + 1.1 * rec[main]["distance_m"] \
        + 0.1 * 1000


def test_wrong_lane_at_lane_end_is_off_route(env_factory):
    env = staged(env_factory, "t-intersection")
    # lane 1 of the western approach only leads straight on, not south
    aid = env.add_agent("w_in", "s_out", lane=1, pos=60.0, speed=8.0)
    env.step({})
    obs = None
    while env.agents:
        obs, rew, term, _, info = env.step({aid: np.zeros(2)})
        assert obs[aid][8] == 0.0  # on-route indicator: this lane does not lead on
    assert info[aid]["outcome"] == "off_route" and term[aid]
    assert rew[aid] == -env.cfg.off_route_penalty


def test_agents_respawn_with_fresh_ids_until_horizon(env_factory):
    env = env_factory("bottleneck", num_agents=6, horizon=400, driver="sumo")
    env.reset(seed=3)
    seen, max_alive, records = set(env.agents), len(env.agents), []
    while env.agents:
        records += ended(env.step({})[4])
        assert not (set(env.agents) - seen) & {r["agent"] for r in records}
        seen |= set(env.agents)
        max_alive = max(max_alive, len(env.agents))
    ids = [r["agent"] for r in records]
    assert len(ids) == len(set(ids)) == len(seen) > 6  # respawned, never reused
    assert max_alive <= 6
    assert max(r["spawn_step"] for r in records) < 400


def test_waiting_irrational_agent_gets_angry_and_its_noise_moves_the_car(env_factory):
    """An irrational agent and a rational twin in the next lane drive towards the neck,
    stop and wait. Only the irrational one's emotion is used for noise. Then both send
    "hold" (accel 0) from standstill: the twin stays put; the irrational car's speed follows
    the recorded noise through SUMO, v' = max(0, v + a dt), a = noise * max accel/decel."""
    import libsumo

    env = staged(env_factory, "bottleneck", emotion="act", irrational_fraction=1.0)
    mad = env.add_agent("we_in", "we_out", lane=0, pos=20.0, speed=0.0, irrational=True)
    calm = env.add_agent("we_in", "we_out", lane=1, pos=20.0, speed=0.0, irrational=False)
    env.step({})
    emotions = []
    for t in range(260):
        accel = 1.0 if t < 40 else -1.0  # drive towards the neck, then stop and wait
        _, _, _, _, info = env.step({a: np.array([accel, 0.0]) for a in (mad, calm)})
        assert info[mad]["irrational"] and not info[calm]["irrational"]
        assert "act_noise" not in info[calm]["noise"]
        emotions.append(info[mad]["emotion"])
    emotions = np.array(emotions)
    assert emotions[:35].max() == 0.0  # improving: calm
    wait = emotions[60:]
    assert wait[-1] == 1.0 and np.all(np.diff(wait) >= 0)  # rising while waiting, capped
    cfg, dt = env.cfg, env.decision_dt
    start = {a: libsumo.vehicle.getDistance(a) for a in (mad, calm)}
    v, matched, noises = 0.0, 0, []
    for _ in range(20):
        _, _, _, _, info = env.step({a: np.array([0.0, 0.0]) for a in (mad, calm)})
        n = float(np.clip(info[mad]["noise"]["act_noise"][0], -1.0, 1.0))
        noises.append(n)
        acc = n * (cfg.max_accel if n >= 0 else cfg.max_decel)
        expected = max(0.0, v + acc * dt)
        v = libsumo.vehicle.getSpeed(mad)
        matched += abs(v - expected) < 0.02
        assert libsumo.vehicle.getSpeed(calm) == 0.0
    assert matched >= 18  # SUMO applied the noisy action (all but rounding at a stop)
    assert libsumo.vehicle.getDistance(calm) == pytest.approx(start[calm])
    assert libsumo.vehicle.getDistance(mad) > start[mad] + 0.1
    assert 0.2 < np.std(noises) < 1.0  # e about 1, std 0.5: the draws are not tiny


def test_obs_noise_is_what_the_irrational_agent_sees_against_a_noise_free_twin_run(
        env_factory):
    """The same staged drive with emotion obs and with emotion off: SUMO moves the same way
    (the actions are scripted), so the two observations differ by the noise alone. Calm:
    identical. Angry (e = 1): the dropped beams read as free space, as many as recorded,
    and the rest carries Gaussian noise of std obs_noise_std."""
    views, infos = {}, {}
    for mode in ("obs", "off"):
        env = staged(env_factory, "bottleneck", emotion=mode, irrational_fraction=1.0)
        aid = env.add_agent("we_in", "we_out", lane=0, pos=20.0, speed=0.0, irrational=True)
        env.step({})
        views[mode], infos[mode] = [], []
        for t in range(230):
            obs, _, _, _, info = env.step({aid: np.array([1.0 if t < 40 else -1.0, 0.0])})
            views[mode].append(obs[aid])
            infos[mode].append(info[aid])
        lidar, cfg = env._lidar, env.cfg
        env.close()
    noisy, clean = np.array(views["obs"]), np.array(views["off"])
    emotion = np.array([i["emotion"] for i in infos["obs"]])
    assert np.array_equal(noisy[emotion == 0.0], clean[emotion == 0.0]) and emotion[0] == 0.0
    angry = np.flatnonzero(emotion == 1.0)
    assert len(angry) >= 20
    residual = []
    for t in angry:
        a, b = noisy[t], clean[t]
        dropped = (a[lidar] == 1.0) & (b[lidar] < 1.0 - 3 * cfg.obs_noise_std)
        assert dropped.sum() <= infos["obs"][t]["noise"]["dropped_beams"]
        # clean values far from the clip at +-1 (which would bias the residual), not dropped
        inside = np.abs(b) < 1.0 - 3 * cfg.obs_noise_std
        inside[lidar] &= ~dropped
        residual.append((a - b)[inside])
    residual = np.concatenate(residual)
    assert np.std(residual) == pytest.approx(cfg.obs_noise_std, rel=0.15)
    assert abs(np.mean(residual)) < 0.03
    recorded = np.mean([infos["obs"][t]["noise"]["dropped_beams"] for t in angry])
    assert recorded == pytest.approx(cfg.obs_drop_prob * (lidar.stop - lidar.start), rel=0.35)


def test_rational_agents_get_no_noise(env_factory):
    env = env_factory("bottleneck", num_agents=6, horizon=30, emotion="both",
                      irrational_fraction=0.0)
    env.reset(seed=0)
    for _ in range(30):
        _, _, _, _, info = env.step({a: np.array([0.3, 0.0]) for a in env.agents})
        assert all(not i["irrational"] and i["noise"] == {} for i in info.values())


@pytest.mark.parametrize("bad, match", [
    ({"emotion": "angry"}, "valid choices: off, obs, act, both"),
    ({"emotion_model": "calm"},
     "unknown emotion model 'calm'; valid choices: stall, peak-drop, sa-level"),
    ({"emotion_sa_calm": 0.0}, "emotion_sa_calm must lie in"),
    ({"emotion_stall_time": 0.0}, "emotion_stall_time must be positive"),
    ({"emotion_sa_threshold": 0.0}, "emotion_sa_threshold must lie in"),
    ({"num_agents": 0}, "num_agents must be a positive"),
    ({"horizon": -3}, "horizon must be a positive"),
    ({"irrational_fraction": 1.5}, "irrational_fraction"),
    ({"warp_speed": 9}, "unknown env option"),
    ({"num_agents": 500}, "spawn slots"),
])
def test_bad_options_fail_clearly(bad, match):
    with pytest.raises(ValueError, match=match):
        make_env("bottleneck", **bad)


def test_unknown_scenario_names_choices():
    with pytest.raises(ValueError, match=re.escape(f"valid choices: {', '.join(SCENARIOS)}")):
        sumo_nets.make_env("highway")


def test_one_simulation_per_process():
    a = make_env("bottleneck", num_agents=2, horizon=5)
    b = make_env("bottleneck", num_agents=2, horizon=5)
    try:
        a.reset(seed=0)
        with pytest.raises(RuntimeError, match="one simulation per process"):
            b.reset(seed=0)
        a.close()
        b.reset(seed=0)  # free once the first is closed
        assert b.agents
    finally:
        a.close()
        b.close()


def test_background_vehicles_are_seen_but_are_not_agents(env_factory):
    import libsumo

    env = env_factory("t-intersection", num_agents=4, background_vehicles=6, horizon=100)
    env.reset(seed=2)
    seen_bg, records = False, []
    for _ in range(60):
        _, _, _, _, info = env.step({a: np.array([0.2, 0.0]) for a in env.agents})
        records += ended(info)
        vehicles = set(libsumo.vehicle.getIDList())
        background = {v for v in vehicles if v.startswith("bg")}
        assert background and not background & set(env.agents)
        assert set(env.agents) <= vehicles
        # infos name agent neighbours only; the observation is built from every vehicle
        assert all(n.startswith("agent") for i in info.values() for n in i["neighbours"])
        assert background <= set(env._state.ids)
        seen_bg |= any(libsumo.vehicle.getTypeID(v) == "oih_background" for v in background)
    assert seen_bg
    assert all(r["agent"].startswith("agent") for r in records)


def test_lateral_action_moves_at_max_lateral_speed(env_factory):
    env = staged(env_factory, "bottleneck")
    aid = env.add_agent("we_in", "we_out", lane=0, pos=20.0, speed=5.0)
    env.step({})
    import libsumo

    ys = []
    for _ in range(15):
        env.step({aid: np.array([0.0, 1.0])})
        ys.append(libsumo.vehicle.getPosition(aid)[1])  # the front bumper: no yaw lag
    expected = env.cfg.max_lat_speed * env.decision_dt
    np.testing.assert_allclose(np.diff(ys), expected, rtol=0.02)


def test_non_finite_actions_are_refused(env_factory):
    env = env_factory("bottleneck", num_agents=2, horizon=20)
    env.reset(seed=0)
    a = env.agents[0]
    with pytest.raises(ValueError, match="finite"):
        env.step({a: np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="2 numbers"):
        env.step({a: np.array([0.1, 0.2, 0.3])})


def test_reset_forgets_hand_placed_agents(env_factory):
    env = staged(env_factory, "bottleneck")
    env.add_agent("we_in", "we_out", lane=0, pos=20.0)
    env.reset(seed=1, options={"initial_agents": 0})
    env.step({})
    assert env.agents == []


@pytest.mark.parametrize("bad, match", [
    ({"max_spawns": -3}, "max_spawns must be a positive"),
    ({"lateral_resolution": 0.0}, "lateral_resolution must be positive"),
    ({"num_agents": 2.5}, "num_agents must be an integer"),
    ({"max_speed": "fast"}, "bad env option value"),
    ({"driver": "sumo", "emotion": "act"}, "SUMO-driven vehicles do not take"),
])
def test_more_bad_options_fail_clearly(bad, match):
    with pytest.raises(ValueError, match=match):
        make_env("bottleneck", **bad)


def test_background_vehicles_do_not_need_spawn_slots():
    # 30 agents take every slot of the T-intersection; background cars still fit
    env = make_env("t-intersection", background_vehicles=5, horizon=10)
    try:
        env.reset(seed=0)
        assert len(env.agents) == 30
    finally:
        env.close()


def _colour_pixels(frame, hex_colour):
    rgb = np.array([int(hex_colour[k:k + 2], 16) for k in (1, 3, 5)])
    return int((np.abs(frame.astype(int) - rgb).sum(axis=-1) <= 6).sum())


def test_rgb_array_frames_show_the_vehicles(env_factory):
    from sumo_nets import render

    env = env_factory("bottleneck", respawn=False, render_mode="rgb_array")
    env.reset(seed=0, options={"initial_agents": 0})
    empty = env.render()
    assert empty.dtype == np.uint8 and empty.ndim == 3 and empty.shape[2] == 3
    assert max(empty.shape[:2]) == render.MAX_PIXELS
    assert _colour_pixels(empty, render.AGENT) == 0
    aid = env.add_agent("we_in", "we_out", lane=0, pos=20.0, speed=8.0, irrational=False)
    env.step({})
    one = env.render()
    assert one.shape == empty.shape
    # a 4.5 x 1.8 m body at about 2.5 px/m: tens of pixels of the agent colour
    assert _colour_pixels(one, render.AGENT) > 10
    for _ in range(10):
        env.step({aid: np.array([1.0, 0.0])})
    moved = env.render()
    changed = np.abs(moved.astype(int) - one.astype(int)).sum(axis=-1) > 0
    assert changed.sum() > 20  # the vehicle moved (and the decision label changed)


def test_rendering_changes_no_record(env_factory):
    def run(render_mode):
        env = env_factory("t-intersection", num_agents=6, horizon=30, emotion="both",
                          irrational_fraction=0.5, render_mode=render_mode)
        out = []
        for _, obs, rew, _, _, info in _drive(env, 40, seed=4):
            if render_mode:
                env.render()
            out.append((sorted((a, o.tobytes()) for a, o in obs.items()), sorted(rew.items()),
                        ended(info)))
        env.close()
        return out

    assert run(None) == run("rgb_array")


def test_render_modes(env_factory):
    env = env_factory("bottleneck", num_agents=2, horizon=5)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert env.metadata["render_fps"] == pytest.approx(1 / env.decision_dt)
    with pytest.raises(ValueError, match="valid choices: rgb_array"):
        make_env("bottleneck", render_mode="human")
