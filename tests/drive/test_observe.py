"""Observation pieces on hand-made states: the pseudo-lidar against brute-force ray casting,
nearest neighbours, the ego frame, self-awareness and emotion."""

import numpy as np
import pytest

from sumo_nets import observe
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


def test_self_awareness_stays_in_unit_interval_and_tracks_speed():
    mood = Mood(window=10)
    for _ in range(500):
        mood.update(0.6, gamma=0.98, gain=3.0)
    assert mood.sa == pytest.approx(0.6, abs=1e-3) and mood.emotion == pytest.approx(0, abs=1e-2)
    for _ in range(500):
        mood.update(1.0, gamma=0.98, gain=3.0)
        assert 0.0 <= mood.sa <= 1.0


def test_emotion_zero_while_improving_then_truncated_exponential_of_drop():
    mood = Mood(window=5)
    for _ in range(100):
        mood.update(0.5, gamma=0.9, gain=3.0)
        assert mood.emotion == 0.0 or mood.sa <= mood.reference
    ref = mood.reference
    seen = []
    for _ in range(40):
        mood.update(0.0, gamma=0.9, gain=3.0)
        seen.append(mood.emotion)
        assert mood.emotion == pytest.approx(min(1.0, np.expm1(3.0 * (ref - mood.sa))))
    assert np.all(np.diff(seen) >= 0) and seen[-1] == 1.0


def test_noise_scales_with_emotion_and_uses_the_given_rng():
    obs = np.zeros(20, dtype=np.float32)
    kw = dict(lidar=slice(0, 10), neighbours=slice(10, 20), neighbour_width=5, std=0.2,
              drop_prob=0.5)
    calm, info = noisy_observation(obs, 0.0, np.random.default_rng(1), **kw)
    assert np.array_equal(calm, obs) and info["obs_std"] == 0.0
    a, ia = noisy_observation(obs, 1.0, np.random.default_rng(1), **kw)
    b, ib = noisy_observation(obs, 1.0, np.random.default_rng(1), **kw)
    assert np.array_equal(a, b) and ia == ib and ia["obs_std"] == 0.2
    act, info = noisy_action(np.array([0.5, 0.0]), 0.5, np.random.default_rng(2), std=0.4)
    assert info["act_std"] == pytest.approx(0.2) and np.all(np.abs(act) <= 1.0)
    assert not np.allclose(act, [0.5, 0.0])
