"""Emotion that bites: in the env, agents that wait get emotional and agents that move do not.

Waiting is `reports.emotion.waiting` (mean speed over the last second below 0.5 m/s). The
criteria, per agent (its longest wait, its highest emotion):
at least 70 % of the agents that waited at least 10 s reach e > 0.5; at most 10 % of the
agents that never waited 2 s do; an agent that waits from its spawn becomes emotional.
"""

import numpy as np

from reports.emotion import longest_wait


def per_agent(series, dt):
    """{agent: (longest wait s, max emotion)} from {agent: [(speed, emotion), ...]}."""
    out = {}
    for a, s in series.items():
        s = np.array(s)
        out[a] = (longest_wait(s[:, 0], dt), float(s[:, 1].max()))
    return out


def criteria(stats):
    """(agents waiting >= 10 s, share of them angry, agents never waiting 2 s, share angry)."""
    long_ = [e for w, e in stats.values() if w >= 10.0]
    short = [e for w, e in stats.values() if w < 2.0]
    return (len(long_), np.mean([e > 0.5 for e in long_]) if long_ else np.nan,
            len(short), np.mean([e > 0.5 for e in short]) if short else np.nan)


def run(env, seed, policy):
    series = {}
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    while env.agents:
        _, _, _, _, info = env.step(policy(env.agents, rng))
        for a, i in info.items():
            series.setdefault(a, []).append((i["speed"], i["emotion"]))
    return per_agent(series, env.decision_dt)


def test_agent_waiting_from_its_spawn_becomes_emotional(env_factory):
    """Placed at rest and kept braking: the case the peak-drop model never saw."""
    emotions = {}
    for model in ("stall", "peak-drop"):
        env = env_factory("bottleneck", respawn=False, emotion="act", irrational_fraction=1.0,
                          emotion_model=model)
        env.reset(seed=0, options={"initial_agents": 0})
        aid = env.add_agent("we_in", "we_out", lane=0, pos=40.0, speed=0.0, irrational=True)
        env.step({})
        e = []
        for _ in range(60):
            _, _, _, _, info = env.step({aid: np.array([-1.0, 0.0])})
            assert info[aid]["speed"] < 0.5
            e.append(info[aid]["emotion"])
        emotions[model] = np.array(e)
        if model == "stall":  # and its action noise follows
            assert info[aid]["noise"]["act_std"] > 0.5 * env.cfg.act_noise_std
        env.close()  # libsumo runs one simulation per process
    assert emotions["stall"][39] > 0.5 and emotions["stall"][-1] == 1.0
    assert emotions["peak-drop"].max() < 0.1  # no peak: the old model stays calm


def test_scripted_queue_at_the_neck(env_factory):
    """A leader stops short of the neck for 25 s; followers arrive (at rest, 6 and 12 m/s)
    and queue behind it keeping a gap; westbound agents drive through the other neck. The
    queued agents get emotional, the westbound ones stay calm, and all calm down once the
    queue moves."""
    env = env_factory("bottleneck", respawn=False, emotion="obs", irrational_fraction=1.0)
    env.reset(seed=0, options={"initial_agents": 0})
    leader = env.add_agent("we_in", "we_out", lane=0, pos=85.0, speed=0.0, irrational=True)
    queue = [leader] + [env.add_agent("we_in", "we_out", lane=0, pos=p, speed=v,
                                      irrational=True)
                        for p, v in ((72.0, 0.0), (40.0, 6.0), (10.0, 12.0))]
    movers = [env.add_agent("ew_in", "ew_out", lane=0, pos=p, speed=v, irrational=True)
              for p, v in ((10.0, 8.0), (40.0, 4.0))]
    info, series, last = {}, {}, {}

    def follow(a):
        """Towards 10 m/s, keeping a gap to the queued agent ahead (positions from infos)."""
        if a not in info:
            return np.array([1.0, 0.0])
        target = 10.0
        if a in queue[1:]:
            ahead = queue[queue.index(a) - 1]
            if ahead in env.agents:
                gap = info[ahead]["x"] - info[a]["x"] - 5.0
                target = min(target, max(0.0, (gap - 3.0) / 1.5))
        dv = target - info[a]["speed"]
        return np.array([np.clip(dv / 0.3 / (3.0 if dv > 0 else 5.0), -1, 1), 0.0])

    for t in range(700):
        if t in (100, 300):
            movers.append(env.add_agent("ew_in", "ew_out", lane=0, pos=10.0, speed=10.0,
                                        irrational=True))
        acts = {a: np.array([-1.0 if t < 250 else 1.0, 0.0]) if a == leader else follow(a)
                for a in env.agents}
        _, _, _, _, info = env.step(acts)
        for a, i in info.items():
            series.setdefault(a, []).append((i["speed"], i["emotion"]))
            last[a] = i
        if not env.agents:
            break
    assert all(last[a]["outcome"] == "success" for a in queue + movers), \
        {a: last[a]["outcome"] for a in queue + movers}
    stats = per_agent(series, env.decision_dt)
    for a in queue:
        wait, e = stats[a]
        assert wait >= 10.0 and e > 0.5, (a, wait, e)
        assert series[a][-1][1] == 0.0  # calm again once it drove off
    for a in movers:
        wait, e = stats[a]
        assert wait < 2.0 and e < 0.1, (a, wait, e)


def test_sumo_drivers_queueing_at_the_neck_meet_the_criteria(env_factory):
    """SUMO's drivers with every spawn slot taken (40 agents) queue at the neck. Respawns
    into any free slot keep 40 cars in the queue; with respawns at the entry only, the queue
    reaches back to the first slots, blocks them, and too few agents wait 10 s to judge."""
    env = env_factory("bottleneck", driver="sumo", emotion="obs", irrational_fraction=1.0,
                      horizon=1000, num_agents=40, respawn_slots="any")
    n_long, angry_long, n_short, angry_short = criteria(run(env, 1, lambda ag, rng: {}))
    assert n_long >= 10 and n_short >= 30
    assert angry_long >= 0.7 and angry_short <= 0.1, (angry_long, angry_short)


def test_random_drivers_stalled_at_spawn_meet_the_criteria(env_factory):
    """The random policy brakes as often as it accelerates: most of its agents crawl near
    their spawn slot (about 1.4 km/h) and must get emotional. (Hardly any of its agents
    never waits 2 s: the calm side is checked on SUMO's drivers and the scripted queue.)"""
    def policy(agents, rng):
        return dict(zip(agents, rng.uniform(-1, 1, (len(agents), 2)).astype(np.float32),
                        strict=True))

    env = env_factory("bottleneck", emotion="both", irrational_fraction=1.0, horizon=500,
                      num_agents=20)
    n_long, angry_long, _, _ = criteria(run(env, 0, policy))
    assert n_long >= 10 and angry_long >= 0.7, (n_long, angry_long)


def test_sa_level_noise_follows_how_slow_the_agent_has_been(env_factory):
    """The sa-level model: an agent placed at rest is fully emotional from its first decision
    (SA starts at 0); one placed at 15 m/s calms down as its SA warms up and stays calm at a
    steady speed, with its noise off; when it then stops, the noise returns as SA falls."""
    env = env_factory("bottleneck", respawn=False, emotion="act", irrational_fraction=1.0,
                      emotion_model="sa-level")
    env.reset(seed=0, options={"initial_agents": 0})
    parked = env.add_agent("we_in", "we_out", lane=0, pos=40.0, speed=0.0, irrational=True)
    cruiser = env.add_agent("ew_in", "ew_out", lane=0, pos=5.0, speed=15.0, irrational=True)
    env.step({})
    calm = env.cfg.emotion_sa_calm
    rows = []
    for t in range(180):
        brake = -1.0 if t >= 70 else 0.0  # the cruiser keeps its speed, then stops
        _, _, _, _, info = env.step({parked: np.array([-1.0, 0.0]),
                                     cruiser: np.array([brake, 0.0])})
        rows.append((info[parked]["emotion"], info[cruiser]["sa"], info[cruiser]["emotion"],
                     info[cruiser]["noise"]["act_std"], info[cruiser]["speed"]))
    parked_e, sa, e, act_std, speed = map(np.array, zip(*rows, strict=True))
    assert parked_e.min() > 0.95
    assert e[0] > 0.9 and e[:10].min() > 0.5  # warming up: SA still near 0
    assert act_std[0] > 0.99 * env.cfg.act_noise_std  # its first action: SA 0, e = 1
    warm = np.flatnonzero(sa >= calm)
    assert len(warm) and 40 <= warm[0] <= 70, warm[:1]  # ~5 s at 15 m/s from SA 0
    # a step's action noise follows the emotion the agent had when it chose the action
    assert np.all(e[warm[0]:70] == 0.0) and np.all(act_std[warm[0] + 1:71] == 0.0)
    stopped = np.flatnonzero(speed < 0.5)
    assert len(stopped) and e[-1] > 0.3 and act_std[-1] > 0.3 * env.cfg.act_noise_std
    env.close()
