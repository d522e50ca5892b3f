"""The driving protocol: every agent can finish (life cap, late spawns) and every task it is
given is achievable (exits reachable from the spawn lane). That SUMO's own drivers finish
under every preset's settings: tests/cli/test_preset_protocol.py."""

from __future__ import annotations

import libsumo
import numpy as np
import pytest
import sumolib

from sumo_nets import SCENARIOS, load_geometry, make_env
from sumo_nets.config import DriveConfig


# ---- every task is achievable -----------------------------------------------------------
def _reachable_edges(net, lane_id: str) -> set[str]:
    """Edges reachable from `lane_id` along the network's connections, with lane changes
    allowed on every edge after the first (the agent may change lanes downstream)."""
    start = net.getLane(lane_id)
    seen_lanes, seen_edges = {start.getID()}, set()
    todo = [start]
    while todo:
        lane = todo.pop()
        for conn in lane.getOutgoing():
            edge = conn.getTo()
            if edge.getID() in seen_edges:
                continue
            seen_edges.add(edge.getID())
            for nxt in edge.getLanes():
                if nxt.getID() not in seen_lanes:
                    seen_lanes.add(nxt.getID())
                    todo.append(nxt)
    return seen_edges


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_no_spawn_is_given_an_exit_it_cannot_reach(scenario):
    geo = load_geometry(scenario)
    net = sumolib.net.readNet(str(geo.net_file), withInternal=True)
    reach = {}
    for slot in geo.slots:
        lane = f"{slot.entry}_{slot.lane}"
        if lane not in reach:
            reach[lane] = _reachable_edges(net, lane)
        assert slot.exits, f"{scenario}: slot on {lane} has no exit"
        assert set(slot.exits) <= set(SCENARIOS[scenario].movements[slot.entry])
        for ex in slot.exits:
            assert ex in reach[lane], f"{scenario}: {lane} cannot reach {ex}"
    # every movement of the scenario is still given from some lane
    given = {(s.entry, ex) for s in geo.slots for ex in s.exits}
    assert given == {(a, b) for a, bs in SCENARIOS[scenario].movements.items() for b in bs}
    # and the env draws from them: the lane each agent actually departs on reaches its exit
    env = make_env(scenario, horizon=30, driver="sumo")
    try:
        for seed in (0, 1):
            _obs, infos = env.reset(seed=seed)
            checked = 0
            for _ in range(30):
                for aid in env.agents:
                    lane = libsumo.vehicle.getLaneID(aid)
                    if libsumo.vehicle.getRoadID(aid) == infos[aid]["entry"]:
                        if lane not in reach:
                            reach[lane] = _reachable_edges(net, lane)
                        assert infos[aid]["exit"] in reach[lane], (scenario, aid, lane)
                        checked += 1
                *_, infos = env.step({})
            assert checked >= SCENARIOS[scenario].num_agents
    finally:
        env.close()


def test_same_seed_same_exits():
    def exits(seed):
        env = make_env("t-intersection", horizon=20)
        try:
            _obs, infos = env.reset(seed=seed)
            return [(a, i["entry"], i["exit"]) for a, i in infos.items()]
        finally:
            env.close()

    assert exits(3) == exits(3)
    assert exits(3) != exits(4)


# ---- every agent can finish -------------------------------------------------------------
def test_life_cap_defaults_and_late_spawn_rule():
    assert DriveConfig().validate().agent_life == 1000  # MetaDrive's per-agent limit
    assert DriveConfig(horizon=100, end_factor=11).validate().agent_life == 1000
    assert DriveConfig(horizon=40).validate().agent_life == 160  # what the cut leaves
    assert DriveConfig(horizon=100, end_factor=3, life_cap=200).validate().agent_life == 200
    with pytest.raises(ValueError, match="life_cap 201 exceeds the 200 decisions") as err:
        DriveConfig(horizon=100, end_factor=3, life_cap=201).validate()
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="end_factor must be at least 2"):
        DriveConfig(end_factor=1).validate()
    with pytest.raises(ValueError, match="life_cap must be a positive integer"):
        DriveConfig(life_cap=0).validate()


def test_an_agent_older_than_the_life_cap_times_out():
    # zero actions from standstill: nobody moves, so every agent lives exactly the cap
    env = make_env("bottleneck", num_agents=4, horizon=20, end_factor=5, life_cap=30)
    try:
        env.reset(seed=0)
        records, truncated = [], set()
        while env.agents:
            *_, truncs, infos = env.step({a: np.zeros(2) for a in env.agents})
            truncated |= {a for a, t in truncs.items() if t}
            records += [i["record"] for i in infos.values() if "record" in i]
    finally:
        env.close()
    assert records and {r["outcome"] for r in records} == {"timeout"}
    assert {r["end_step"] - r["spawn_step"] for r in records} == {30}
    assert truncated == {r["agent"] for r in records}
    assert max(r["end_step"] for r in records) < 5 * 20  # before the cut


# ---- respawns never appear in front of a moving car ------------------------------------
def _respawn_positions(respawn_slots: str) -> list[float]:
    """Lane positions (m) at which the agents respawned after the start depart, SUMO's
    drivers driving the T-intersection for 40 s (the first trips end after about 17 s)."""
    env = make_env("t-intersection", horizon=400, driver="sumo", respawn_slots=respawn_slots)
    try:
        env.reset(seed=0)
        seen, positions = set(env.agents), []
        for _ in range(400):
            env.step({})
            for aid in env.agents:
                if aid not in seen:
                    seen.add(aid)
                    positions.append(libsumo.vehicle.getLanePosition(aid))
    finally:
        env.close()
    return positions


def test_respawns_take_only_each_lanes_first_slot_by_default():
    geo = load_geometry("t-intersection")
    first = {s.pos for s in geo.slots if s.order == 0}
    later = {s.pos for s in geo.slots if s.order > 0}
    assert len(first) == 1 and min(later) > max(first)
    assert DriveConfig().respawn_slots == "entry"
    # one decision of SUMO's acceleration from rest moves a car a few centimetres
    entry = _respawn_positions("entry")
    assert len(entry) >= 10 and max(entry) < max(first) + 1.0
    anywhere = _respawn_positions("any")
    assert len(anywhere) >= 10 and max(anywhere) > min(later)


def test_unknown_respawn_rule_is_refused():
    with pytest.raises(ValueError, match="unknown respawn_slots 'front'; valid choices: "
                                         "entry, any"):
        DriveConfig(respawn_slots="front").validate()


def _rear_ends_of_new_cars(respawn_slots: str) -> int:
    """Rear-end crashes in which one party had been on the road under 3 s, every agent at
    full throttle straight ahead for 40 s, episodes of seeds 0 and 1."""
    env = make_env("t-intersection", horizon=400, end_factor=2, respawn_slots=respawn_slots)
    records = []
    try:
        for seed in (0, 1):
            env.reset(seed=seed)
            while env.agents:
                *_, infos = env.step({a: np.array([1.0, 0.0], np.float32) for a in env.agents})
                records += [{**i["record"], "seed": seed} for i in infos.values()
                            if "record" in i]
    finally:
        env.close()
    born = {(r["seed"], r["agent"]): r["spawn_step"] for r in records}
    return sum(1 for r in records if r["outcome"] == "crash" and r["crash_kind"] == "collision"
               and r["end_step"] - max(born[r["seed"], r["agent"]],
                                       born.get((r["seed"], r["crash_with"]), -10**6)) < 30)


def test_entry_respawns_remove_rear_ends_into_new_cars():
    # at full throttle, gaps between cars that started together never close; a car put at
    # rest in front of a moving one is hit within seconds
    assert _rear_ends_of_new_cars("any") >= 6  # both parties count: 14 with these seeds
    assert _rear_ends_of_new_cars("entry") == 0


# ---- agents that end without success stay on the road for delay_done decisions ----------
def _after_the_end(delay_done: int, **options) -> tuple[list[dict], dict[str, list]]:
    """Every agent at full throttle straight ahead on the T-intersection, seed 0: the
    records, and per ended agent (speed, x, y) after each later decision it is still in
    SUMO, with whether any agent listed it as a neighbour then."""
    env = make_env("t-intersection", horizon=300, end_factor=2, delay_done=delay_done,
                   **options)
    records, after = [], {}
    try:
        env.reset(seed=0)
        while env.agents:
            *_, infos = env.step({a: np.array([1.0, 0.0], np.float32) for a in env.agents})
            ids = set(libsumo.vehicle.getIDList())
            listed = {n for a in env.agents for n in env._recs[a].neighbours}
            for aid in after:
                if aid in ids:
                    x, y = libsumo.vehicle.getPosition(aid)
                    after[aid].append((libsumo.vehicle.getSpeed(aid), x, y, aid in listed))
            for info in infos.values():
                if "record" in info:
                    records.append(info["record"])
                    after[info["record"]["agent"]] = []
    finally:
        env.close()
    return records, after


def test_crashed_agents_stay_stopped_for_delay_done_decisions_then_leave():
    records, after = _after_the_end(25)
    # the episode ends with its last agent and takes every vehicle out: crashes in its last
    # 25 decisions are cut short
    last = max(r["end_step"] for r in records)
    crashed = [r["agent"] for r in records if r["outcome"] == "crash"
               and r["end_step"] + 25 < last]
    assert len(crashed) >= 10
    for aid in crashed:
        seen = after[aid]
        # there, stopped, through each of the next 25 decisions, gone after the 26th
        assert len(seen) == 25, (aid, len(seen))
        speeds, xs, ys, listed = zip(*seen, strict=True)
        assert max(speeds) == 0.0
        assert max(xs) - min(xs) < 1e-6 and max(ys) - min(ys) < 1e-6
        assert not any(listed)  # an obstacle now, nobody's neighbour
    # successes leave at once, as before
    assert all(after[r["agent"]] == [] for r in records if r["outcome"] == "success")
    # the default takes crashed agents out within the decision, as runs before the option
    records0, after0 = _after_the_end(0)
    assert DriveConfig().delay_done == 0
    assert all(seen == [] for seen in after0.values())
    # the wrecks block the junction: more agents crash at full throttle
    crashes = sum(r["outcome"] == "crash" for r in records)
    assert crashes > sum(r["outcome"] == "crash" for r in records0)


def test_timed_out_agents_stop_where_they_are_for_delay_done_decisions():
    # a fifth of full throttle from standstill: every agent lives exactly the cap and is
    # still rolling (about 1.8 m/s) when it times out; then it stands 10 decisions where it
    # was (one agent first, three respawn a decision later, so that the episode goes on)
    env = make_env("bottleneck", num_agents=4, horizon=200, end_factor=5, life_cap=30,
                   delay_done=10)
    last_seen, ended, stood = {}, {}, {}
    try:
        env.reset(seed=0, options={"initial_agents": 1})
        for t in range(1, 121):
            *_, infos = env.step({a: np.array([0.2, 0.0], np.float32) for a in env.agents})
            for info in infos.values():
                if "record" in info:
                    rec = info["record"]
                    ended[rec["agent"]] = rec
                    stood[rec["agent"]] = []
            for aid in libsumo.vehicle.getIDList():
                last_seen[aid] = t
                if aid in ended and t > ended[aid]["end_step"]:
                    stood[aid].append((libsumo.vehicle.getSpeed(aid),
                                       *libsumo.vehicle.getPosition(aid)))
    finally:
        env.close()
    done = [r for r in ended.values() if r["end_step"] <= 100]
    assert len(done) >= 6 and {r["outcome"] for r in done} == {"timeout"}
    assert {last_seen[r["agent"]] - r["end_step"] for r in done} == {10}
    assert min(r["mean_speed_kmh"] for r in done) > 1.0  # they were moving
    for r in done:
        speeds, xs, ys = zip(*stood[r["agent"]], strict=True)
        assert max(speeds) == 0.0 and max(xs) - min(xs) < 1e-6 and max(ys) - min(ys) < 1e-6


@pytest.mark.parametrize("value", [-1, 2.5, True])
def test_a_bad_delay_done_is_refused(value):
    with pytest.raises(ValueError, match="delay_done"):
        DriveConfig(delay_done=value).validate()
