"""GAE(λ) on hand-computed values: truncation bootstraps, termination does not."""

import numpy as np
import pytest

from algos.gae import compute_gae, contiguous_order

GAMMA, LAM = 0.9, 0.5

# Two agents in one flat batch: agent 0 runs 3 steps and is truncated (horizon) with
# V(final obs) = 2.0; agent 1 runs 2 steps and terminates (its final value, 100, must be
# ignored).
REWARDS = [1.0, 2.0, 3.0, 0.0, 10.0]
VALUES = [0.5, 1.0, 1.5, 1.0, 2.0]
TERMINATED = [False, False, False, False, True]
TRUNCATED = [False, False, True, False, False]
FINAL_VALUES = [2.0, 100.0]


def next_values_from(values, segment_end, final_values):
    """V(o_{t+1}) per step: the next row's value inside a segment, the segment's final
    value at its end (the collector's job in training, rebuilt here to feed the tests)."""
    nxt = np.empty(len(values))
    nxt[:-1] = np.asarray(values, float)[1:]
    nxt[np.asarray(segment_end, bool)] = final_values
    return nxt


def _gae(lam: float = LAM, final_values: list[float] = FINAL_VALUES):
    ends = np.logical_or(TERMINATED, TRUNCATED)
    nxt = next_values_from(VALUES, ends, final_values)
    return compute_gae(REWARDS, VALUES, nxt, TERMINATED, TRUNCATED, GAMMA, lam)


def test_gae_hand_computed_truncation_and_termination():
    adv, ret = _gae()
    # Agent 0 (truncated, bootstrap 2.0): δ = [1 + .9·1 − .5, 2 + .9·1.5 − 1, 3 + .9·2 − 1.5]
    #   = [1.4, 2.35, 3.3]; A2 = 3.3, A1 = 2.35 + .45·3.3, A0 = 1.4 + .45·A1.
    # Agent 1 (terminated, no bootstrap): δ = [0 + .9·2 − 1, 10 − 2] = [0.8, 8];
    #   A1 = 8, A0 = 0.8 + .45·8.
    expected = [3.12575, 3.835, 3.3, 4.4, 8.0]
    np.testing.assert_allclose(adv, expected, rtol=1e-12)
    np.testing.assert_allclose(ret, np.add(expected, VALUES), rtol=1e-12)


def test_lambda_one_gives_bootstrapped_discounted_returns():
    _, ret = _gae(lam=1.0)
    # Agent 0: G2 = 3 + .9·2, G1 = 2 + .9·G2, G0 = 1 + .9·G1; agent 1: 10, 0 + .9·10.
    np.testing.assert_allclose(ret, [6.688, 6.32, 4.8, 9.0, 10.0], rtol=1e-12)


def test_final_value_matters_at_truncation_only():
    adv_a, _ = _gae(final_values=[2.0, 100.0])
    adv_b, _ = _gae(final_values=[0.0, -50.0])
    # Changing the truncated segment's bootstrap moves all of agent 0's advantages ...
    assert np.all(adv_a[:3] != adv_b[:3])
    np.testing.assert_allclose(adv_a[2] - adv_b[2], GAMMA * 2.0)
    # ... and the terminated segment's final value is never used.
    np.testing.assert_array_equal(adv_a[3:], adv_b[3:])


def test_terminated_and_truncated_together_count_as_termination():
    adv, _ = compute_gae([1.0], [0.5], [7.0], [True], [True], GAMMA, LAM)
    np.testing.assert_allclose(adv, [0.5])


def test_unflagged_last_step_is_an_error():
    with pytest.raises(ValueError, match="last step"):
        compute_gae([1.0, 1.0], [0.0, 0.0], [0.0, 0.0], [False, False], [True, False])


def test_interleaved_buffer_reordered_per_agent_gives_the_same_advantages():
    # The same two trajectories as stored by a rollout, step by step: agent "b" (2 steps)
    # spawned one step after agent "a" (3 steps).
    keys = np.array(["a", "a", "b", "a", "b"])
    src = [0, 1, 3, 2, 4]  # row k of the buffer is row src[k] of the contiguous layout
    order = contiguous_order(keys)
    np.testing.assert_array_equal(order, [0, 1, 3, 2, 4])
    r, v = np.take(REWARDS, src), np.take(VALUES, src)
    term, trunc = np.take(TERMINATED, src), np.take(TRUNCATED, src)
    r, v, term, trunc = r[order], v[order], term[order], trunc[order]
    nxt = next_values_from(v, term | trunc, FINAL_VALUES)
    adv, _ = compute_gae(r, v, nxt, term, trunc, GAMMA, LAM)
    np.testing.assert_allclose(adv, _gae()[0])
