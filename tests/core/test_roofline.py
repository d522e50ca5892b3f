"""The roofline's FLOP count runs the work and counts its backward; its timing leaves the
thread count and refuses bad settings. The count of a real model is tested against a hand
derivation in tests/nav/test_agents.py."""

import pytest
import torch

from algos.roofline import bound, flops_of


def test_a_product_and_its_backward_count_six_mkn():
    m, k, n = 7, 11, 13
    x = torch.randn(m, k, requires_grad=True)
    w = torch.randn(k, n, requires_grad=True)

    def work():
        y = x @ w
        y.tanh().sum().backward()  # elementwise work is not counted
        return y.shape

    flops, shape = flops_of(work)
    # forward 2mkn; backward: dL/dx and dL/dw, 2mkn each
    assert flops == 6 * m * k * n
    assert shape == (m, n)


def test_bound_refuses_work_without_products():
    with pytest.raises(ValueError, match="positive"):
        bound(0.0, 1e9)


def test_matmul_rate_leaves_the_thread_count_and_refuses_bad_settings():
    from algos.roofline import matmul_rate

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        matmul_rate(threads=1, seconds=0.05, size=64)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    for bad in ({"threads": 0}, {"seconds": 0.0}, {"size": 0}):
        with pytest.raises(ValueError, match="positive"):
            matmul_rate(**bad)
