"""The MLP builder: where batch normalisation goes."""

import pytest
import torch as th
from torch import nn

from sb3_skilltree.common.torch_layers import build_mlp, make_activation


def test_build_mlp_places_the_batch_normalisation() -> None:
    mlp = build_mlp(3, [8, 8], nn.ReLU, True)
    kinds = [type(module) for module in mlp]
    assert kinds == [nn.BatchNorm1d, nn.Linear, nn.BatchNorm1d, nn.ReLU, nn.Linear, nn.BatchNorm1d, nn.ReLU]
    assert mlp(th.randn(5, 3)).shape == (5, 8)
    assert [type(module) for module in build_mlp(3, [8], nn.Tanh, False)] == [nn.Linear, nn.Tanh]


def test_build_mlp_without_hidden_layers_keeps_the_input_width() -> None:
    assert len(build_mlp(3, [], nn.ReLU, False)) == 0
    assert [type(module) for module in build_mlp(3, [], nn.ReLU, True)] == [nn.BatchNorm1d]


@pytest.mark.parametrize("activation_fn", [nn.ReLU, nn.LeakyReLU, nn.ReLU6, nn.Hardtanh])
@pytest.mark.parametrize("batch_norm", [False, True])
@pytest.mark.parametrize("training", [True, False])
def test_in_place_activations_give_the_same_outputs_and_gradients(activation_fn, batch_norm, training) -> None:
    th.manual_seed(0)
    mlp = build_mlp(3, [8, 8], activation_fn, batch_norm).train(training)
    assert all(module.inplace for module in mlp if isinstance(module, activation_fn))
    # The same layers with the activations built as given (not in place)
    reference = nn.Sequential(*(activation_fn() if isinstance(module, activation_fn) else module for module in mlp))
    x = th.randn(16, 3)
    results = []
    for net in (mlp, reference):
        net.zero_grad()
        out = net(x)
        out.square().sum().backward()
        results.append((out.detach(), [param.grad.clone() for param in net.parameters()]))
    assert th.equal(results[0][0], results[1][0])
    for in_place, given in zip(results[0][1], results[1][1], strict=True):
        assert th.equal(in_place, given)


def test_other_activations_are_built_as_given() -> None:
    assert make_activation(nn.ELU).inplace is False
    assert isinstance(make_activation(nn.Tanh), nn.Tanh)


class _MyReLU(nn.ReLU):
    pass


def test_subclasses_are_not_made_in_place() -> None:
    assert make_activation(_MyReLU).inplace is False
