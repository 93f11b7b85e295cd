"""Batch renormalisation (Ioffe 2017) against its definition and against nn.BatchNorm1d; the MLP builder."""

import pytest
import torch as th
import torch.nn.functional as F
from torch import nn

from sb3_skilltree.common.torch_layers import BatchRenorm1d, build_mlp, check_batch_norm


def make_layer(**kwargs) -> BatchRenorm1d:
    th.manual_seed(0)
    layer = BatchRenorm1d(4, **kwargs)
    with th.no_grad():
        layer.weight.copy_(th.tensor([1.0, 2.0, 0.5, -1.0]))
        layer.bias.copy_(th.tensor([0.0, 1.0, -1.0, 0.5]))
    return layer


def set_running_stats(layer: BatchRenorm1d, mean: th.Tensor, var: th.Tensor) -> None:
    layer.running_mean.copy_(mean)
    layer.running_var.copy_(var)


def test_open_clips_give_the_running_statistics_in_training_with_the_batch_gradient() -> None:
    layer = make_layer(warmup_steps=0, r_max=100.0, d_max=100.0)
    mean, var = th.tensor([1.0, -2.0, 0.0, 3.0]), th.tensor([4.0, 0.25, 1.0, 9.0])
    set_running_stats(layer, mean, var)
    x = (th.randn(64, 4) * 2 + 1).requires_grad_()
    # The value is that of the running statistics (what evaluation mode gives) ...
    y = layer(x)
    expected = (x - mean) / (var + layer.eps).sqrt() * layer.weight + layer.bias
    th.testing.assert_close(y, expected)
    # ... while the gradient goes through the batch statistics, scaled by the constant r
    weights = th.randn(64, 4)
    (grad,) = th.autograd.grad((y * weights).sum(), x)
    x_ref = x.detach().clone().requires_grad_()
    y_bn = F.batch_norm(x_ref, None, None, layer.weight.detach(), layer.bias.detach(), training=True, eps=layer.eps)
    (grad_bn,) = th.autograd.grad((y_bn * weights).sum(), x_ref)
    r = (x.detach().var(0, unbiased=False) + layer.eps).sqrt() / (var + layer.eps).sqrt()
    th.testing.assert_close(grad, grad_bn * r)
    # Evaluation mode gives that same value from the same running statistics (the training pass moved them)
    assert not th.equal(layer.running_mean, mean)
    set_running_stats(layer, mean, var)
    layer.eval()
    th.testing.assert_close(layer(x), expected)


def test_first_warmup_batch_is_plain_batch_normalisation() -> None:
    layer = make_layer(warmup_steps=100)
    set_running_stats(layer, th.full((4,), 5.0), th.full((4,), 100.0))
    x = th.randn(32, 4)
    reference = F.batch_norm(x, None, None, layer.weight, layer.bias, training=True, eps=layer.eps)
    th.testing.assert_close(layer(x), reference)


def test_clips_open_linearly_during_warmup() -> None:
    layer = make_layer(warmup_steps=100, r_max=3.0, d_max=5.0)
    layer.num_batches_tracked.fill_(50)
    r_max, d_max = layer._clip_bounds()
    assert r_max.item() == pytest.approx(2.0) and d_max.item() == pytest.approx(2.5)
    layer.num_batches_tracked.fill_(1000)
    r_max, d_max = layer._clip_bounds()
    assert r_max.item() == pytest.approx(3.0) and d_max.item() == pytest.approx(5.0)
    # A batch far from the running statistics is corrected by the clipped r and d only
    layer.num_batches_tracked.fill_(50)
    set_running_stats(layer, th.zeros(4), th.ones(4))
    x = th.randn(32, 4) * 10 + 20
    std_b = (x.var(0, unbiased=False) + layer.eps).sqrt()
    x_hat = (x - x.mean(0)) / std_b * 2.0 + 2.5
    th.testing.assert_close(layer(x), x_hat * layer.weight + layer.bias)


def test_running_statistics_follow_batch_norm_and_eval_mode_leaves_them() -> None:
    layer = BatchRenorm1d(4, momentum=0.05)
    reference = nn.BatchNorm1d(4, momentum=0.05, eps=layer.eps)
    for _ in range(5):
        x = th.randn(16, 4) * 3 - 1
        layer(x), reference(x)
    th.testing.assert_close(layer.running_mean, reference.running_mean)
    th.testing.assert_close(layer.running_var, reference.running_var)
    assert layer.num_batches_tracked.item() == 5
    layer.eval()
    before = [buf.clone() for buf in layer.buffers()]
    layer(th.randn(1, 4))
    for a, b in zip(before, layer.buffers(), strict=True):
        assert th.equal(a, b)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_features": 0}, "num_features"),
        ({"num_features": True}, "num_features"),
        ({"eps": 0.0}, "eps"),
        ({"momentum": 0.0}, "momentum"),
        ({"momentum": 1.5}, "momentum"),
        ({"r_max": 0.5}, "r_max"),
        ({"d_max": -1.0}, "d_max"),
        ({"warmup_steps": -1}, "warmup_steps"),
        ({"warmup_steps": 1.5}, "warmup_steps"),
    ],
)
def test_bad_arguments_are_named(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        BatchRenorm1d(**{"num_features": 4, **kwargs})


@pytest.mark.parametrize("name", ["eps", "momentum", "r_max", "d_max"])
@pytest.mark.parametrize("bad", [None, "3", True])
def test_non_numbers_are_named(name: str, bad: object) -> None:
    with pytest.raises(TypeError, match=f"`{name}` must be a number"):
        BatchRenorm1d(4, **{name: bad})


def test_lower_clips_bind_for_a_narrow_batch_below_the_running_mean() -> None:
    layer = make_layer(warmup_steps=0, r_max=2.0, d_max=1.0)
    set_running_stats(layer, th.full((4,), 10.0), th.full((4,), 4.0))
    x = th.randn(32, 4) * 0.01  # std_B / std ~ 0.005 < 1 / r_max, (mean_B - mean) / std ~ -5 < -d_max
    std_b = (x.var(0, unbiased=False) + layer.eps).sqrt()
    x_hat = (x - x.mean(0)) / std_b * 0.5 - 1.0
    th.testing.assert_close(layer(x), x_hat * layer.weight + layer.bias)


def test_bad_inputs_are_named() -> None:
    layer = BatchRenorm1d(4)
    with pytest.raises(ValueError, match=r"shape \(batch, 4\)"):
        layer(th.randn(8, 3))
    with pytest.raises(ValueError, match="at least 2 samples"):
        layer(th.randn(1, 4))
    layer.eval()
    assert layer(th.randn(1, 4)).shape == (1, 4)


def test_check_batch_norm() -> None:
    for value in (False, True, "renorm"):
        assert check_batch_norm(value) == value
    with pytest.raises(ValueError, match="`batch_norm` must be one of"):
        check_batch_norm("batch")
    for bad in (1, None, 0.5):
        with pytest.raises(TypeError, match="`batch_norm` must be a bool or 'renorm'"):
            check_batch_norm(bad)


@pytest.mark.parametrize("batch_norm, norm_class", [(True, nn.BatchNorm1d), ("renorm", BatchRenorm1d)])
@pytest.mark.parametrize("layer_norm", [False, True])
def test_build_mlp_places_the_normalisation(batch_norm: bool | str, norm_class: type[nn.Module], layer_norm: bool) -> None:
    mlp = build_mlp(3, [8, 8], nn.ReLU, batch_norm, layer_norm)
    kinds = [type(module) for module in mlp]
    hidden_norm = nn.LayerNorm if layer_norm else norm_class
    assert kinds == [norm_class, nn.Linear, hidden_norm, nn.ReLU, nn.Linear, hidden_norm, nn.ReLU]
    assert mlp(th.randn(5, 3)).shape == (5, 8)
    assert [type(module) for module in build_mlp(3, [8], nn.Tanh, False)] == [nn.Linear, nn.Tanh]
