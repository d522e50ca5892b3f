"""algos.tanh: numpy's values, torch's derivatives (first, second, forward mode, vmap)."""

import math

import pytest
import torch
from torch.func import grad, jvp, vmap

from algos.tanh import MIN_NUMEL, Tanh, tanh, uses_numpy

pytestmark = pytest.mark.usefixtures("one_thread")


def big(dtype=torch.float64, scale=3.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(64, MIN_NUMEL // 32, generator=g, dtype=torch.float64) * scale).to(dtype)


def test_values_match_the_exact_tanh_to_a_few_ulp_including_saturation_and_specials():
    x = big(torch.float32)
    x[0, :6] = torch.tensor([0.0, -0.0, 1e-30, 20.0, -20.0, 9.0])
    x[1, :3] = torch.tensor([float("inf"), float("-inf"), float("nan")])
    assert uses_numpy(x)
    y = tanh(x)
    assert y.dtype == torch.float32 and y.shape == x.shape
    exact = torch.tensor([math.tanh(v) for v in x.flatten().tolist()],
                         dtype=torch.float64).view_as(x)
    ulp = torch.finfo(torch.float32).eps
    torch.testing.assert_close(y.double(), exact, rtol=4 * ulp, atol=1e-30, equal_nan=True)
    assert y[0, 3] == 1.0 and y[0, 4] == -1.0 and y[1, 0] == 1.0 and y[1, 1] == -1.0
    assert torch.isnan(y[1, 2])


def test_strided_input_gives_the_values_of_its_elements():
    x = big(torch.float32).t()[::2]  # transposed and stepped: not contiguous
    assert not x.is_contiguous() and uses_numpy(x)
    torch.testing.assert_close(tanh(x), torch.tanh(x.contiguous()), rtol=1e-6, atol=1e-7)


def test_first_and_second_derivatives_are_exact():
    x = (big(scale=1.5)[:, :64]).repeat(1, 2).requires_grad_()  # 8,192 elements
    assert uses_numpy(x)
    assert torch.autograd.gradcheck(tanh, (x,), fast_mode=True)
    assert torch.autograd.gradgradcheck(tanh, (x,), fast_mode=True)


def test_second_order_gradient_through_a_layer_equals_torchs():
    # the shape of SAVN's meta-gradient: d/dw of a function of d loss / d w
    w = torch.randn(64, 128, dtype=torch.float64, requires_grad=True)
    x = torch.randn(128, 64, dtype=torch.float64)

    def meta(act):
        loss = act(x @ w).pow(2).sum()
        (g,) = torch.autograd.grad(loss, w, create_graph=True)
        return torch.autograd.grad(g.pow(2).sum(), w)[0]

    torch.testing.assert_close(meta(tanh), meta(torch.tanh))


def test_forward_mode_product_equals_the_derivative():
    import torch.autograd.forward_ad as fwad

    x, v = big(), big(seed=1)
    assert uses_numpy(x)
    with fwad.dual_level():  # autograd's forward mode: the custom function's own rule
        y, dy = fwad.unpack_dual(tanh(fwad.make_dual(x, v)))
    torch.testing.assert_close(y, torch.tanh(x))
    torch.testing.assert_close(dy, v * (1 - torch.tanh(x) ** 2))


def test_torch_func_transforms_nest_as_torchs_tanh():
    """Inside torch.func (CoPO's jvp, vmap, grad) it is torch's tanh: forward over forward
    and per-sample gradients come out as torch's (a custom rule gave zero for the first)."""
    x, v = big(), big(seed=1)

    def second(fn):
        return jvp(lambda a: jvp(fn, (a,), (v,))[1], (x,), (v,))[1]

    torch.testing.assert_close(second(tanh), second(torch.tanh))
    assert second(tanh).abs().max() > 1

    def f(row, w):
        return tanh(row.repeat(MIN_NUMEL // row.numel()) * w).sum()

    w = torch.tensor(0.7, dtype=torch.float64)
    per_row = vmap(grad(f, argnums=1), in_dims=(0, None))(x, w)
    loop = torch.stack([grad(f, argnums=1)(r, w) for r in x])
    torch.testing.assert_close(per_row, loop)
    rows = x.view(2, -1)
    torch.testing.assert_close(vmap(tanh, in_dims=1)(rows.t().contiguous()), torch.tanh(rows))


def test_neg_views_are_read_as_their_values():
    x = torch._neg_view(big())
    torch.testing.assert_close(tanh(x), torch.tanh(x.resolve_neg()))


def test_bfloat16_is_the_float32_value_rounded_with_bfloat16_gradients():
    x = big(torch.bfloat16).requires_grad_()
    assert uses_numpy(x)
    y = tanh(x)
    assert y.dtype == torch.bfloat16
    assert torch.equal(y, torch.tanh(x.detach().float()).to(torch.bfloat16))
    y.sum().backward()
    assert x.grad.dtype == torch.bfloat16
    torch.testing.assert_close(x.grad.float(), 1 - y.detach().float() ** 2, rtol=1e-2,
                               atol=1e-2)


@pytest.mark.parametrize("case", ["half", "small", "int"])
def test_other_inputs_are_torchs_own_tanh(case):
    x = {"half": big(torch.float16), "small": big(torch.float32)[:2, :8],
         "int": torch.arange(-3, 5)}[case]
    assert not uses_numpy(x)
    expected = torch.tanh(x)
    out = tanh(x)
    assert out.dtype == expected.dtype
    assert torch.equal(out, expected)


def test_module_has_no_state_and_runs_under_autocast():
    net = torch.nn.Sequential(torch.nn.Linear(128, 256), Tanh(), torch.nn.Linear(256, 1))
    assert list(Tanh().state_dict()) == []
    x = torch.randn(64, 128)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = net(x)
    assert out.dtype == torch.bfloat16
    ref = torch.nn.Sequential(net[0], torch.nn.Tanh(), net[2])
    torch.testing.assert_close(net(x), ref(x), rtol=1e-6, atol=1e-6)
