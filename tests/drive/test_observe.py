"""Observation pieces on hand-made states: the pseudo-lidar against brute-force ray casting,
nearest neighbours, the ego frame, self-awareness and emotion (both models)."""

import numpy as np
import pytest

from sumo_nets import observe
from sumo_nets.config import EMOTION_MODELS
from sumo_nets.emotion import Mood, noisy_action, noisy_observation
from sumo_nets.sim import VEHICLE_LENGTH, VEHICLE_WIDTH, State


def make_state(centre, heading, speed=None):
    centre = np.asarray(centre, dtype=float)
    m = len(centre)
    z = np.zeros(m)
    return State([f"v{i}" for i in range(m)], {f"v{i}": i for i in range(m)}, centre, centre,
                 np.asarray(heading, dtype=float), z if speed is None else np.asarray(speed),
                 [""] * m, z, z, z, np.zeros(m, dtype=np.int64))


def distances(st, rows):
    d = np.linalg.norm(st.centre[rows][:, None] - st.centre[None], axis=-1)
    d[np.arange(len(rows)), rows] = np.inf
    return d


def brute_lidar(st, rows, beams=72, rng_m=40.0):
    r = VEHICLE_WIDTH / 2
    offs = np.linspace(-(VEHICLE_LENGTH / 2 - r), VEHICLE_LENGTH / 2 - r, 3)
    out = np.ones((len(rows), beams))
    for i, a in enumerate(rows):
        for b in range(beams):
            ang = st.heading[a] + 2 * np.pi * b / beams
            u = np.array([np.cos(ang), np.sin(ang)])
            best = np.inf
            for j in range(len(st.ids)):
                if j == a:
                    continue
                fwd = np.array([np.cos(st.heading[j]), np.sin(st.heading[j])])
                for o in offs:
                    c = st.centre[j] + o * fwd - st.centre[a]
                    t = c @ u
                    p2 = c @ c - t * t
                    if t > 0 and p2 <= r * r and c @ c > r * r:
                        best = min(best, t - np.sqrt(r * r - p2))
            out[i, b] = min(best / rng_m, 1.0)
    return out


def test_lidar_matches_brute_force_ray_casting():
    rng = np.random.default_rng(0)
    st = make_state(rng.uniform(-30, 30, (25, 2)), rng.uniform(-np.pi, np.pi, 25))
    rows = np.arange(8)
    fast = observe.lidar(st, rows, distances(st, rows), 72, 40.0)
    slow = brute_lidar(st, rows)
    assert (slow < 1).sum() > 50  # the scene actually has returns
    np.testing.assert_allclose(fast, slow, atol=1e-9)


def test_lidar_car_ahead_reads_its_rear_bumper():
    # ego at the origin facing east, another car 10 m ahead (centre to centre), same heading
    st = make_state([[0, 0], [10, 0]], [0.0, 0.0])
    scan = observe.lidar(st, np.array([0]), distances(st, np.array([0])), 72, 40.0)[0]
    assert scan[0] == pytest.approx((10 - VEHICLE_LENGTH / 2) / 40, abs=1e-9)
    assert scan[36] == 1.0  # nothing behind
    assert (scan < 1).sum() <= 5


def test_nearest_neighbours_sorted_and_masked_by_radius():
    st = make_state([[0, 0], [30, 0], [5, 0], [-60, 0], [0, 12]], [0.0] * 5)
    rows, mask, _ = observe.nearest(st, np.array([0]), 40.0, 4)
    assert rows[0].tolist() == [2, 4, 1, 3]
    assert mask[0].tolist() == [True, True, True, False]


def test_neighbour_block_in_ego_frame():
    # ego faces north; a car 10 m to its east, i.e. on its right, moving east at 5 m/s
    st = make_state([[0, 0], [10, 0]], [np.pi / 2, 0.0], speed=[0.0, 5.0])
    rows, mask, _ = observe.nearest(st, np.array([0]), 40.0, 2)
    block = observe.neighbour_block(st, np.array([0]), rows, mask, 40.0, 20.0)[0]
    np.testing.assert_allclose(block[0], [0.0, -0.25, 0.0, -5 / 40, 1.0], atol=1e-12)
    np.testing.assert_allclose(block[1], 0.0)  # empty slot


def drive(mood, r_speed, seconds):
    """Feed `mood` a constant speed term for `seconds`; its emotion after each decision."""
    out = []
    for _ in range(round(seconds / mood.dt)):
        mood.update(r_speed)
        out.append(mood.emotion)
    return np.array(out)


def test_self_awareness_tracks_speed_with_a_five_second_time_constant():
    for model in EMOTION_MODELS:
        mood = Mood(window=10, model=model)
        drive(mood, 0.6, 50.0)
        assert mood.sa == pytest.approx(0.6, abs=1e-3)
        assert mood.emotion == pytest.approx(0, abs=1e-2)
        # from 0.6 to full speed: halfway (0.8) after ln 2 time constants, 3.5 s of SA's
        # 5 s (gamma 0.98 per 0.1 s decision), then settles at the speed it is fed
        steps = 0
        while mood.sa < 0.8:
            mood.update(1.0)
            steps += 1
        assert steps == 35
        drive(mood, 1.0, 60.0)
        assert mood.sa == pytest.approx(1.0, abs=1e-4) and mood.emotion == 0.0


def test_stall_waiting_from_spawn_gets_angry_within_stall_time():
    """Queued from its spawn (no peak to drop from): calm for a second, e > 0.5 after
    about 0.6 T, 1 after T seconds of no progress."""
    for stall_time in (4.0, 6.0, 8.0):
        mood = Mood(window=10, stall_time=stall_time)
        e = drive(mood, 0.0, stall_time + 2.0)  # standing still
        at = {s: e[round(s * stall_time / mood.dt) - 1] for s in (0.15, 0.5, 0.65, 1.0)}
        assert at[0.15] < 0.25 and at[0.5] < 0.5 < at[0.65] and at[1.0] == 1.0, at
        assert np.all(np.diff(e) >= 0) and e[-1] == 1.0
    crawl = Mood(window=10, stall_time=6.0)
    e = drive(crawl, 0.4 / 20.0, 8.0)  # crawling at 0.4 m/s (1.4 km/h): no progress either
    assert e[round(4.5 / crawl.dt)] > 0.5 and e[-1] == 1.0


def test_stall_stopping_after_driving_gets_angry_once_sa_is_low():
    mood = Mood(window=10)
    drive(mood, 0.25, 30.0)  # 5 m/s in traffic: SA about 0.25
    e = drive(mood, 0.0, 14.0)  # then it stops behind a queue
    assert e[: round(4.0 / mood.dt)].max() == 0.0  # SA still high: braking is not a stall
    assert e[round(10.0 / mood.dt) - 1] > 0.5 and e[-1] == 1.0


def test_stall_drains_while_sa_improves_and_never_fires_while_moving():
    mood = Mood(window=10)
    assert drive(mood, 0.0, 60.0)[-1] == 1.0  # a long wait
    e = drive(mood, 0.5, 4.0)  # it drives off at 10 m/s
    assert np.all(np.diff(e) <= 0) and e[round(1.5 / mood.dt)] < 0.5 and e[-1] == 0.0
    for speed in (2.5, 5.0, 10.0, 20.0):  # steady driving from the spawn, m/s
        for start in (0.0, speed):  # departing from rest (3 m/s^2) or at speed
            m = Mood(window=10)
            v, e = start, []
            for _ in range(1000):
                v = min(speed, v + 0.3)
                m.update(v / 20.0)
                e.append(m.emotion)
            assert max(e) < 0.1, (speed, start, max(e))
    go = Mood(window=10)  # stop-and-go: 1.5 s stopped, 1.5 s at 4 m/s, for a minute
    e = np.concatenate([np.concatenate([drive(go, 0.0, 1.5), drive(go, 0.2, 1.5)])
                        for _ in range(20)])
    assert e.max() < 0.5


def test_peak_drop_model_is_kept_for_ablations():
    """The earlier model: e follows the drop of SA from its held peak; the values are those
    of the code before the stall model (window 5, gamma 0.9, kappa 3)."""
    mood = Mood(window=5, gamma=0.9, model="peak-drop", gain=3.0)
    e = np.concatenate([drive(mood, r, n / 10) for r, n in
                        ((0.5, 60), (0.0, 30), (0.8, 20), (0.1, 30))])
    expected = {59: 0.0, 62: 0.500457, 65: 1.0, 89: 1.0, 95: 0.0, 109: 0.0, 112: 0.635777,
                139: 1.0}
    assert {k: round(float(e[k]), 6) for k in expected} == expected
    queued = Mood(window=10, model="peak-drop")
    assert drive(queued, 0.0, 30.0).max() == 0.0  # its blind spot: no peak, no anger


def test_noise_scales_with_emotion_and_uses_the_given_rng():
    obs = np.zeros(20, dtype=np.float32)
    kw = dict(lidar=slice(0, 10), neighbours=slice(10, 20), neighbour_width=5, std=0.2,
              drop_prob=0.5)
    calm, info = noisy_observation(obs, 0.0, np.random.default_rng(1), **kw)
    assert np.array_equal(calm, obs) and info["obs_std"] == 0.0
    a, ia = noisy_observation(obs, 1.0, np.random.default_rng(1), **kw)
    b, ib = noisy_observation(obs, 1.0, np.random.default_rng(1), **kw)
    assert np.array_equal(a, b) and ia == ib and ia["obs_std"] == 0.2
    # action noise at e = 0.5, std 0.4: draws of spread 0.2 around the action, and the
    # action sent is the action plus the recorded draw (clipped only at +-1)
    rng = np.random.default_rng(2)
    draws = []
    for _ in range(4000):
        act, info = noisy_action(np.array([0.1, -0.2]), 0.5, rng, std=0.4)
        np.testing.assert_allclose(act, np.clip([0.1, -0.2] + np.array(info["act_noise"]),
                                                -1, 1), atol=1e-6)
        draws.append(act - [0.1, -0.2])
    draws = np.array(draws)
    assert draws.std(axis=0) == pytest.approx([0.2, 0.2], rel=0.05)
    assert np.abs(draws.mean(axis=0)).max() < 0.01
