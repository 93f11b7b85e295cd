"""Torch layers shared by the package's networks: the hidden-layer MLP builder and batch renormalisation."""

from typing import Any

import torch as th
from torch import nn

#: What ``batch_norm`` accepts: off, batch normalisation, or batch renormalisation (``"renorm"``)
BATCH_NORMS = (False, True, "renorm")


def check_batch_norm(batch_norm: Any) -> bool | str:
    """
    :param batch_norm: The ``batch_norm`` argument
    :return: It, unchanged (``False``, ``True`` or ``"renorm"``)
    :raises TypeError: if it is neither a bool nor a string
    :raises ValueError: if it is a string other than ``"renorm"``
    """
    if isinstance(batch_norm, bool):
        return batch_norm
    if not isinstance(batch_norm, str):
        raise TypeError(f"`batch_norm` must be a bool or 'renorm', got {batch_norm!r}")
    if batch_norm != "renorm":
        raise ValueError(f"`batch_norm` must be one of {BATCH_NORMS}, got {batch_norm!r}")
    return str(batch_norm)


class BatchRenorm1d(nn.Module):
    """
    Batch renormalisation (Ioffe 2017, arXiv:1702.03275) for inputs of shape (batch, num_features).

    In training, the batch is normalised with its own statistics and then corrected towards the running ones,
    ``x_hat = (x - mean_B) / std_B * r + d`` with ``r = clip(std_B / std, 1 / r_max, r_max)`` and
    ``d = clip((mean_B - mean) / std, -d_max, d_max)`` treated as constants (no gradient). Once the clips do not
    bind, training and evaluation (which uses the running statistics only) give the same output, so a network in
    training mode and its copy in evaluation mode (a target network, the acting policy) agree; plain batch
    normalisation only agrees on average. CrossQ (Bhatt et al. 2024) relies on it for its critic.

    The clips are opened gradually: ``r_max`` grows linearly from 1 and ``d_max`` from 0 over the first
    ``warmup_steps`` training batches, so the layer starts as batch normalisation while the running statistics
    are still poor (Ioffe ramps them too; CrossQ switches from batch normalisation to the full clips at once).

    :param num_features: Number of features (the size of the last dimension)
    :param eps: Added to the variances before the square root
    :param momentum: Weight of each training batch in the running mean and variance (exponential average)
    :param r_max: Largest correction of the scale (``r`` lies in ``[1 / r_max, r_max]``), >= 1
    :param d_max: Largest correction of the shift, in running standard deviations, >= 0
    :param warmup_steps: Number of training batches over which the clips open (0: open from the start)
    """

    running_mean: th.Tensor
    running_var: th.Tensor
    num_batches_tracked: th.Tensor

    def __init__(
        self,
        num_features: int,
        eps: float = 1e-3,
        momentum: float = 0.01,
        r_max: float = 3.0,
        d_max: float = 5.0,
        warmup_steps: int = 100_000,
    ):
        super().__init__()
        if isinstance(num_features, bool) or not isinstance(num_features, int) or num_features < 1:
            raise ValueError(f"`num_features` must be a positive int, got {num_features!r}")
        for name, value in (("eps", eps), ("momentum", momentum), ("r_max", r_max), ("d_max", d_max)):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"`{name}` must be a number, got {value!r}")
        if not eps > 0:
            raise ValueError(f"`eps` must be > 0, got {eps}")
        if not 0 < momentum <= 1:
            raise ValueError(f"`momentum` must be in (0, 1], got {momentum}")
        if not r_max >= 1:
            raise ValueError(f"`r_max` must be >= 1, got {r_max}")
        if not d_max >= 0:
            raise ValueError(f"`d_max` must be >= 0, got {d_max}")
        if isinstance(warmup_steps, bool) or not isinstance(warmup_steps, int) or warmup_steps < 0:
            raise ValueError(f"`warmup_steps` must be an int >= 0, got {warmup_steps!r}")
        self.num_features = num_features
        self.eps = float(eps)
        self.momentum = float(momentum)
        self.r_max = float(r_max)
        self.d_max = float(d_max)
        self.warmup_steps = warmup_steps
        self.weight = nn.Parameter(th.ones(num_features))
        self.bias = nn.Parameter(th.zeros(num_features))
        self.register_buffer("running_mean", th.zeros(num_features))
        self.register_buffer("running_var", th.ones(num_features))
        self.register_buffer("num_batches_tracked", th.tensor(0, dtype=th.long))

    def _clip_bounds(self) -> tuple[th.Tensor, th.Tensor]:
        """
        :return: The current ``r_max`` and ``d_max`` (tensors, so no host read per batch)
        """
        if self.warmup_steps == 0:
            progress = th.ones((), device=self.running_mean.device)
        else:
            progress = (self.num_batches_tracked.float() / self.warmup_steps).clamp(max=1.0)
        return 1.0 + (self.r_max - 1.0) * progress, self.d_max * progress

    def forward(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: A batch of shape (batch, num_features); in training mode it needs at least 2 rows
        :return: The renormalised batch, same shape
        """
        if x.dim() != 2 or x.shape[1] != self.num_features:
            raise ValueError(f"BatchRenorm1d expects inputs of shape (batch, {self.num_features}), got {tuple(x.shape)}")
        running_std = (self.running_var + self.eps).sqrt()
        if not self.training:
            return (x - self.running_mean) / running_std * self.weight + self.bias
        if x.shape[0] < 2:
            raise ValueError("BatchRenorm1d needs at least 2 samples per batch in training mode")
        batch_mean = x.mean(dim=0)
        batch_var = x.var(dim=0, unbiased=False)
        batch_std = (batch_var + self.eps).sqrt()
        r_max, d_max = self._clip_bounds()
        with th.no_grad():
            r = th.clamp(batch_std / running_std, min=1.0 / r_max, max=r_max)
            d = th.clamp((batch_mean - self.running_mean) / running_std, min=-d_max, max=d_max)
            # Running statistics as nn.BatchNorm1d keeps them: the unbiased variance, an exponential average
            n = x.shape[0]
            self.running_mean.lerp_(batch_mean, self.momentum)
            self.running_var.lerp_(batch_var * n / (n - 1), self.momentum)
            self.num_batches_tracked.add_(1)
        x_hat = (x - batch_mean) / batch_std * r + d
        return x_hat * self.weight + self.bias

    def extra_repr(self) -> str:
        return (
            f"{self.num_features}, eps={self.eps}, momentum={self.momentum}, r_max={self.r_max}, d_max={self.d_max}, "
            f"warmup_steps={self.warmup_steps}"
        )


def _batch_norm_layer(width: int, batch_norm: bool | str) -> nn.Module:
    return BatchRenorm1d(width) if batch_norm == "renorm" else nn.BatchNorm1d(width)


def build_mlp(
    input_dim: int, net_arch: list[int], activation_fn: type[nn.Module], batch_norm: bool | str, layer_norm: bool = False
) -> nn.Sequential:
    """
    Hidden layers of one MLP: ``Linear -> [BatchNorm1d | BatchRenorm1d | LayerNorm] -> activation`` per entry of
    ``net_arch``.

    With ``batch_norm`` the input is normalised too, as in DDPG and NAF (Gu et al., section 6); ``"renorm"`` uses
    ``BatchRenorm1d`` wherever batch normalisation would go. With ``layer_norm`` the hidden layers use layer
    normalisation instead (the input keeps its batch normalisation when ``batch_norm`` is also set): per-sample
    statistics, the same in training and evaluation.

    :param input_dim: Size of the input features
    :param net_arch: Width of each hidden layer (may be empty)
    :param activation_fn: Activation function class
    :param batch_norm: ``False``, ``True`` (batch normalisation) or ``"renorm"`` (batch renormalisation) on the
        input (and after every hidden ``Linear``, unless ``layer_norm``)
    :param layer_norm: Whether to add layer normalisation after every hidden ``Linear``
    :return: The hidden layers (the output width is ``net_arch[-1]``, or ``input_dim`` when empty)
    """
    layers: list[nn.Module] = [_batch_norm_layer(input_dim, batch_norm)] if batch_norm else []
    last_dim = input_dim
    for width in net_arch:
        layers.append(nn.Linear(last_dim, width))
        if layer_norm:
            layers.append(nn.LayerNorm(width))
        elif batch_norm:
            layers.append(_batch_norm_layer(width, batch_norm))
        layers.append(activation_fn())
        last_dim = width
    return nn.Sequential(*layers)
