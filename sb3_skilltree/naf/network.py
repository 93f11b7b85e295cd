"""The Q-network of Normalized Advantage Functions (NAF, Gu et al. 2016, arXiv:1603.00748) and the checks of its options."""

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn
from torch.nn import functional as F

from sb3_skilltree.common.torch_layers import build_mlp

#: Options removed in 0.1.0 (no shipped configuration used them; see docs/changelog.md), each with the value that
#: behaves like the code that stays: a saved model or policy holding that value still loads, any other is refused.
REMOVED_OPTIONS: dict[str, Any] = {
    "mu_squash": "tanh",
    "layer_norm": False,
    "use_target_network": True,
    "mu_regularization": 0.0,
    "mu_regularization_threshold": 0.0,
}


def removed_option_error(name: str, value: Any) -> TypeError:
    """
    :param name: A removed option (a key of ``REMOVED_OPTIONS``, or ``batch_norm`` for ``"renorm"``)
    :param value: The value it was given
    :return: The error that names it
    """
    return TypeError(f"NAF option {name}={value!r} was removed in 0.1.0; see docs/changelog.md (Breaking Changes)")


def drop_removed_options(options: dict[str, Any]) -> dict[str, Any]:
    """
    What a file saved before 0.1.0 holds, without the removed options that had their neutral value.

    :param options: Saved constructor arguments (policy kwargs or the algorithm's saved attributes)
    :return: A copy without the removed options
    :raises TypeError: if a removed option has any other value, naming it
    """
    for name, neutral in REMOVED_OPTIONS.items():
        if name in options and not (type(options[name]) is type(neutral) and options[name] == neutral):
            raise removed_option_error(name, options[name])
    return {key: value for key, value in options.items() if key not in REMOVED_OPTIONS}


def check_flag(name: str, value: Any) -> bool:
    """
    :param name: The argument's name, for the message
    :param value: The value to check
    :return: It, if it is a bool
    :raises TypeError: otherwise (naming the removal for ``batch_norm="renorm"``)
    """
    if name == "batch_norm" and value == "renorm":
        raise removed_option_error(name, value)
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be a bool, got {type(value).__name__} ({value!r})")
    return value


def check_batch_norm_input(batch_norm_input: Any, batch_norm: bool) -> bool:
    """
    :param batch_norm_input: The ``batch_norm_input`` policy kwarg
    :param batch_norm: The (checked) ``batch_norm`` policy kwarg
    :return: ``batch_norm_input``
    :raises TypeError: if it is not a bool
    :raises ValueError: if it is off without ``batch_norm`` (it would change nothing)
    """
    check_flag("batch_norm_input", batch_norm_input)
    if not batch_norm_input and not batch_norm:
        raise ValueError("batch_norm_input=False only applies with batch_norm=True (without it nothing is normalised)")
    return batch_norm_input


class NAFOutput(NamedTuple):
    """
    Everything one forward pass of the NAF network gives for a batch of (observation, action) pairs.

    :param q_values: Q(x, u) = V(x) + A(x, u), shape (batch, 1)
    :param values: V(x), shape (batch, 1)
    :param advantages: A(x, u) = -1/2 (u - mu(x))^T P(x) (u - mu(x)), shape (batch, 1)
    :param log_det: log det P(x), shape (batch,)
    :param mu: The greedy action mu(x) = tanh(m(x)), shape (batch, action_dim)
    """

    q_values: th.Tensor
    values: th.Tensor
    advantages: th.Tensor
    log_det: th.Tensor
    mu: th.Tensor


class NAFNetwork(BasePolicy):
    """
    The NAF Q-network: a state value V(x), a greedy action mu(x) and the Cholesky factor L(x) of the
    positive definite matrix P(x) = L(x) L(x)^T (Gu et al., section 4, eq. 2-3).

    The greedy action is ``tanh``-squashed so it lies in the scaled action space [-1, 1]; since the advantage
    is a concave quadratic with its maximum at mu(x), mu(x) is also the argmax of Q over that box, and
    max_u Q(x, u) = V(x).

    :param observation_space: Observation space
    :param action_space: Action space (a bounded ``Box``)
    :param features_extractor: Features extractor (shared by the three heads)
    :param features_dim: Number of features the extractor outputs
    :param net_arch: Hidden layer widths, of the shared trunk or of each head's MLP
    :param activation_fn: Activation function
    :param share_trunk: One MLP feeding three linear heads (``True``) or one MLP per head (``False``, as in the paper)
    :param batch_norm: Whether to use batch normalisation on the input and hidden layers
    :param max_log_diag: Bound on the log of L's diagonal (softly enforced with ``tanh``), so that
        ``exp`` cannot overflow and P stays well conditioned
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param batch_norm_input: With ``batch_norm``, whether the observation is normalised too (as in the paper); off,
        only the hidden layers are, so that a feature constant in training (a flat course's terrain scan, variance 0)
        is not amplified ~300-fold by the normaliser's ``eps`` once it varies (docs/naf.md, "On the courses")
    """

    action_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        share_trunk: bool = True,
        batch_norm: bool = False,
        max_log_diag: float = 5.0,
        normalize_images: bool = True,
        batch_norm_input: bool = True,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,
        )
        if net_arch is None:
            net_arch = [200, 200]
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.features_dim = features_dim
        self.share_trunk = check_flag("share_trunk", share_trunk)
        self.batch_norm = check_flag("batch_norm", batch_norm)
        self.batch_norm_input = check_batch_norm_input(batch_norm_input, self.batch_norm)
        self.max_log_diag = float(max_log_diag)
        self.action_dim = n = int(np.prod(action_space.shape))
        latent_dim = net_arch[-1] if len(net_arch) > 0 else features_dim

        # V, mu and the n(n+1)/2 entries of L: linear heads on one trunk, or one MLP each (the paper)
        head_sizes = (1, n, n * (n + 1) // 2)
        self.trunk = (
            build_mlp(features_dim, net_arch, activation_fn, batch_norm, batch_norm_input) if share_trunk else nn.Sequential()
        )
        heads = [
            nn.Linear(latent_dim, size)
            if share_trunk
            else nn.Sequential(
                build_mlp(features_dim, net_arch, activation_fn, batch_norm, batch_norm_input), nn.Linear(latent_dim, size)
            )
            for size in head_sizes
        ]
        self.value_net, self.mu_net, self.l_net = heads

        # The L head outputs the n (pre-exp) diagonal entries first, then the n(n-1)/2 strictly lower ones.
        # Their positions in the flattened n x n matrix are computed once here, so that L is assembled with
        # a single ``index_copy`` per forward pass (no Python loop, no ``tril`` masking).
        rows, cols = th.tril_indices(n, n, offset=-1)
        diag = th.arange(n)
        flat_index = th.cat((diag * n + diag, rows * n + cols))
        self.register_buffer("tril_flat_index", flat_index, persistent=False)
        # Row and column of each strictly lower entry, for the quadratic form without L (``evaluate``)
        self.register_buffer("tril_rows", rows, persistent=False)
        self.register_buffer("tril_cols", cols, persistent=False)
        self.tril_flat_index: th.Tensor
        self.tril_rows: th.Tensor
        self.tril_cols: th.Tensor

    def _latent(self, obs: PyTorchObs) -> th.Tensor:
        return self.trunk(self.extract_features(obs, self.features_extractor))

    def _heads(self, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """
        The raw outputs of the three heads: V(x), m(x) (mu before ``tanh``) and L's entries (diagonal, lower).

        On a shared trunk the three linear heads run as one matrix product of the stacked weights: one GEMM of width
        1 + n + n(n+1)/2 instead of three narrow ones (~3x faster for the heads on CPU, forward and backward), split
        into views by one ``split`` (one backward op). Its float32 results can differ from the separate products in the
        last bits (another summation blocking; ~1e-7 relative), so this path is used in training only; acting
        (``forward``) keeps the separate ``mu_net``.

        :param latent: Trunk output (the features themselves when the heads are separate)
        :return: V(x) of shape (batch, 1), m(x) of shape (batch, n), L's n pre-exp diagonal entries and its
            n(n-1)/2 strictly lower ones
        """
        n = self.action_dim
        if not self.share_trunk:
            return self.value_net(latent), self.mu_net(latent), *self._l_entries(latent)
        heads = (self.value_net, self.mu_net, self.l_net)
        weight = th.cat([head.weight for head in heads])  # type: ignore[misc]
        bias = th.cat([head.bias for head in heads])  # type: ignore[misc]
        values, mu_raw, diagonal, lower = F.linear(latent, weight, bias).split((1, n, n, n * (n - 1) // 2), dim=1)
        return values, mu_raw, diagonal, lower

    def _cholesky(self, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        :param latent: Trunk output (the features themselves when the heads are separate)
        :return: L(x) of shape (batch, n, n) and log diag L(x) of shape (batch, n)
        """
        return self._cholesky_from_entries(*self._l_entries(latent))

    def _l_entries(self, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        :param latent: Trunk output (the features themselves when the heads are separate)
        :return: The L head's n pre-exp diagonal entries and its n(n-1)/2 strictly lower ones
        """
        n = self.action_dim
        diagonal, lower = self.l_net(latent).split((n, n * (n - 1) // 2), dim=1)
        return diagonal, lower

    def _log_diagonal(self, diagonal: th.Tensor) -> th.Tensor:
        """
        log diag L(x): exponentiated, the diagonal keeps P = L L^T positive definite; the ``tanh`` bound keeps ``exp``
        finite.

        :param diagonal: The L head's n pre-exp diagonal entries, shape (batch, n)
        """
        return self.max_log_diag * th.tanh(diagonal / self.max_log_diag)

    def _cholesky_from_entries(self, diagonal: th.Tensor, lower: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        :param diagonal: The L head's n pre-exp diagonal entries, shape (batch, n)
        :param lower: Its n(n-1)/2 strictly lower entries, row by row, shape (batch, n(n-1)/2)
        :return: L(x) of shape (batch, n, n) and log diag L(x) of shape (batch, n)
        """
        n = self.action_dim
        log_diag = self._log_diagonal(diagonal)
        values = th.cat((th.exp(log_diag), lower), dim=1)
        flat = values.new_zeros(values.shape[0], n * n).index_copy(1, self.tril_flat_index, values)
        return flat.view(-1, n, n), log_diag

    def value(self, obs: PyTorchObs) -> th.Tensor:
        """
        The state value V(x) = max_u Q(x, u), without computing mu or L.

        :param obs: Observation
        :return: V(x), shape (batch, 1)
        """
        return self.value_net(self._latent(obs))

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """
        The greedy action mu(x), in the scaled action space [-1, 1].

        :param obs: Observation
        :return: mu(x), shape (batch, action_dim)
        """
        return th.tanh(self.mu_net(self._latent(obs)))

    def evaluate(self, obs: PyTorchObs, actions: th.Tensor) -> NAFOutput:
        """
        Q(x, u) and its parts for scaled actions ``u`` (Gu et al., section 4, eq. 2-3).

        The quadratic form is computed as A = -1/2 ||L^T (u - mu)||^2, without building P, nor L itself: with
        d = u - mu, (L^T d)_j = L_jj d_j + sum_{i > j} L_ij d_i, one product for the diagonal and one for the lower
        entries, summed into their columns by one ``index_add_`` (in ``L``'s row order, the order of the matrix
        product it replaces; three ops and their backward instead of six).

        :param obs: Observation
        :param actions: Actions in the scaled space [-1, 1], shape (batch, action_dim)
        :return: Q-values, values, advantages, log det P and mu(x)
        """
        values, mu_raw, diagonal, lower = self._heads(self._latent(obs))
        log_diag = self._log_diagonal(diagonal)
        mu = th.tanh(mu_raw)
        deviation = actions - mu
        projected = (th.exp(log_diag) * deviation).index_add_(
            1, self.tril_cols, lower * deviation.index_select(1, self.tril_rows)
        )
        advantages = projected.square().sum(dim=1, keepdim=True).mul_(-0.5)
        return NAFOutput(values + advantages, values, advantages, 2.0 * log_diag.sum(dim=1), mu)

    def mu_and_cholesky(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """
        The greedy action and the Cholesky factor of P.

        :param obs: Observation
        :return: mu(x) of shape (batch, n) and L(x) of shape (batch, n, n)
        """
        latent = self._latent(obs)
        chol, _ = self._cholesky(latent)
        return th.tanh(self.mu_net(latent)), chol

    def precision(self, obs: PyTorchObs) -> th.Tensor:
        """
        The matrix P(x) = L(x) L(x)^T of the advantage term.

        :param obs: Observation
        :return: P(x), shape (batch, n, n)
        """
        _, chol = self.mu_and_cholesky(obs)
        return chol @ chol.transpose(1, 2)

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self(observation)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                share_trunk=self.share_trunk,
                batch_norm=self.batch_norm,
                batch_norm_input=self.batch_norm_input,
                max_log_diag=self.max_log_diag,
                features_extractor=self.features_extractor,
            )
        )
        return data
