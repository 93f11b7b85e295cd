"""Torch layers shared by the package's networks: the hidden-layer MLP builder."""

from torch import nn


def build_mlp(input_dim: int, net_arch: list[int], activation_fn: type[nn.Module], batch_norm: bool) -> nn.Sequential:
    """
    Hidden layers of one MLP: ``Linear -> [BatchNorm1d] -> activation`` per entry of ``net_arch``.

    With ``batch_norm`` the input is normalised too, as in DDPG and NAF (Gu et al., section 6).

    :param input_dim: Size of the input features
    :param net_arch: Width of each hidden layer (may be empty)
    :param activation_fn: Activation function class
    :param batch_norm: Whether to add batch normalisation on the input and after every hidden ``Linear``
    :return: The hidden layers (the output width is ``net_arch[-1]``, or ``input_dim`` when empty)
    """
    layers: list[nn.Module] = [nn.BatchNorm1d(input_dim)] if batch_norm else []
    last_dim = input_dim
    for width in net_arch:
        layers.append(nn.Linear(last_dim, width))
        if batch_norm:
            layers.append(nn.BatchNorm1d(width))
        layers.append(activation_fn())
        last_dim = width
    return nn.Sequential(*layers)
