"""Torch layers shared by the package's networks: the hidden-layer MLP builder."""

from torch import nn

#: Activations that run in place after a ``Linear`` or ``BatchNorm1d`` with the same outputs and gradients, bit for bit
#: (neither layer keeps its output for the backward pass, and these compute their gradient from their result); one
#: allocation less per layer. Others (ELU: another gradient formula in place; RReLU: random) are built as given.
INPLACE_ACTIVATIONS: tuple[type[nn.Module], ...] = (nn.ReLU, nn.LeakyReLU, nn.ReLU6, nn.Hardtanh)


def make_activation(activation_fn: type[nn.Module]) -> nn.Module:
    """
    :param activation_fn: Activation function class
    :return: An instance, in place when it is one of ``INPLACE_ACTIVATIONS`` (the class itself, not a subclass)
    """
    if activation_fn in INPLACE_ACTIVATIONS:
        return activation_fn(inplace=True)  # type: ignore[call-arg]
    return activation_fn()


def build_mlp(
    input_dim: int, net_arch: list[int], activation_fn: type[nn.Module], batch_norm: bool, normalize_input: bool = True
) -> nn.Sequential:
    """
    Hidden layers of one MLP: ``Linear -> [BatchNorm1d] -> activation`` per entry of ``net_arch`` (the activation in
    place where that is exact, see ``INPLACE_ACTIVATIONS``).

    With ``batch_norm`` the input is normalised too, as in DDPG and NAF (Gu et al., section 6), unless
    ``normalize_input`` is off.

    :param input_dim: Size of the input features
    :param net_arch: Width of each hidden layer (may be empty)
    :param activation_fn: Activation function class
    :param batch_norm: Whether to add batch normalisation on the input and after every hidden ``Linear``
    :param normalize_input: With ``batch_norm``, whether the input is normalised too (off: only the hidden layers)
    :return: The hidden layers (the output width is ``net_arch[-1]``, or ``input_dim`` when empty)
    """
    layers: list[nn.Module] = [nn.BatchNorm1d(input_dim)] if batch_norm and normalize_input else []
    last_dim = input_dim
    for width in net_arch:
        layers.append(nn.Linear(last_dim, width))
        if batch_norm:
            layers.append(nn.BatchNorm1d(width))
        layers.append(make_activation(activation_fn))
        last_dim = width
    return nn.Sequential(*layers)
