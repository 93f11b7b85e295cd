"""The MLP builder: where batch normalisation goes."""

import torch as th
from torch import nn

from sb3_skilltree.common.torch_layers import build_mlp


def test_build_mlp_places_the_batch_normalisation() -> None:
    mlp = build_mlp(3, [8, 8], nn.ReLU, True)
    kinds = [type(module) for module in mlp]
    assert kinds == [nn.BatchNorm1d, nn.Linear, nn.BatchNorm1d, nn.ReLU, nn.Linear, nn.BatchNorm1d, nn.ReLU]
    assert mlp(th.randn(5, 3)).shape == (5, 8)
    assert [type(module) for module in build_mlp(3, [8], nn.Tanh, False)] == [nn.Linear, nn.Tanh]


def test_build_mlp_without_hidden_layers_keeps_the_input_width() -> None:
    assert len(build_mlp(3, [], nn.ReLU, False)) == 0
    assert [type(module) for module in build_mlp(3, [], nn.ReLU, True)] == [nn.BatchNorm1d]
