"""Networks for Normalized Advantage Functions (NAF, Gu et al. 2016, arXiv:1603.00748)."""

import math
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_skilltree.common.torch_layers import build_mlp, check_batch_norm

#: How mu(x) is brought into the scaled action space [-1, 1] (``mu_squash``)
MU_SQUASHES = ("tanh", "clip")

# Adam's fused kernel (one call for the whole step, ~10% faster NAF updates on CPU) exists on CPU from torch 2.4
_FUSED_ADAM = tuple(int(part) for part in th.__version__.split(".")[:2]) >= (2, 4)


class NAFOutput(NamedTuple):
    """
    Everything one forward pass of the NAF network gives for a batch of (observation, action) pairs.

    :param q_values: Q(x, u) = V(x) + A(x, u), shape (batch, 1)
    :param values: V(x), shape (batch, 1)
    :param advantages: A(x, u) = -1/2 (u - c)^T P(x) (u - c) with c = mu(x) = tanh(m(x)), or c = m(x) with
        ``mu_squash="clip"``, shape (batch, 1)
    :param log_det: log det P(x), shape (batch,)
    :param mu_raw: The mu head's output before ``tanh`` or clipping, shape (batch, action_dim)
    :param next_values: Q(x', mu(x')) from the same forward pass (V(x') with ``tanh``), shape (batch, 1), when next
        observations were given
    """

    q_values: th.Tensor
    values: th.Tensor
    advantages: th.Tensor
    log_det: th.Tensor
    mu_raw: th.Tensor
    next_values: th.Tensor | None = None


def check_mu_squash(mu_squash: Any) -> str:
    """
    :param mu_squash: The ``mu_squash`` argument
    :return: It, as a plain ``str``
    :raises TypeError: if it is not a string
    :raises ValueError: if it is not one of ``MU_SQUASHES``
    """
    if not isinstance(mu_squash, str):
        raise TypeError(f"`mu_squash` must be a string, one of {MU_SQUASHES}, got {mu_squash!r}")
    if mu_squash not in MU_SQUASHES:
        raise ValueError(f"`mu_squash` must be one of {MU_SQUASHES}, got {mu_squash!r}")
    return str(mu_squash)


def concat_observations(first: PyTorchObs, second: PyTorchObs) -> PyTorchObs:
    """
    :param first: A batch of observations (a tensor, or a dict of tensors)
    :param second: Another batch of the same kind
    :return: Both batches stacked along the batch dimension (key by key for dicts)
    """
    if isinstance(first, dict):
        assert isinstance(second, dict)
        return {key: th.cat((first[key], second[key])) for key in first}
    assert isinstance(second, th.Tensor)
    return th.cat((first, second))


class NAFNetwork(BasePolicy):
    """
    The NAF Q-network: a state value V(x), a greedy action mu(x) and the Cholesky factor L(x) of the
    positive definite matrix P(x) = L(x) L(x)^T (Gu et al., section 4).

    The greedy action is ``tanh``-squashed so it lies in the scaled action space [-1, 1]; since the advantage
    is a concave quadratic with its maximum at mu(x), mu(x) is also the argmax of Q over that box. With
    ``mu_squash="clip"`` the mu head stays linear: the advantage is centred on that unbounded m(x), so its gradient
    does not vanish when the best action lies on a bound (``tanh``'s does, in its flat tails), and the policy acts
    with clip(m(x), -1, 1). The greedy value is then Q(x, clip(m(x))) <= V(x), the value of the action taken; for
    more than one action dimension with a non-diagonal P, clip(m(x)) need not be the argmax of Q over the box.

    :param observation_space: Observation space
    :param action_space: Action space (a bounded ``Box``)
    :param features_extractor: Features extractor (shared by the three heads)
    :param features_dim: Number of features the extractor outputs
    :param net_arch: Hidden layer widths, of the shared trunk or of each head's MLP
    :param activation_fn: Activation function
    :param share_trunk: One MLP feeding three linear heads (``True``) or one MLP per head (``False``, as in the paper)
    :param batch_norm: Normalisation on the input and hidden layers: ``False``, ``True`` (batch normalisation)
        or ``"renorm"`` (batch renormalisation, ``BatchRenorm1d``: once its clips open, training and evaluation agree)
    :param layer_norm: Whether to use layer normalisation on the hidden layers (instead of batch normalisation there)
    :param max_log_diag: Bound on the log of L's diagonal (softly enforced with ``tanh``), so that
        ``exp`` cannot overflow and P stays well conditioned
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param mu_squash: ``"tanh"`` (mu(x) = tanh(m(x)), the default) or ``"clip"`` (a linear m(x), acting with its clip)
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
        batch_norm: bool | str = False,
        max_log_diag: float = 5.0,
        normalize_images: bool = True,
        layer_norm: bool = False,
        mu_squash: str = "tanh",
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,
        )
        self.mu_squash = check_mu_squash(mu_squash)
        if net_arch is None:
            net_arch = [200, 200]
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.features_dim = features_dim
        self.share_trunk = share_trunk
        self.batch_norm = check_batch_norm(batch_norm)
        self.layer_norm = layer_norm
        self.max_log_diag = float(max_log_diag)
        self.action_dim = n = int(np.prod(action_space.shape))
        latent_dim = net_arch[-1] if len(net_arch) > 0 else features_dim

        # V, mu and the n(n+1)/2 entries of L: linear heads on one trunk, or one MLP each (the paper)
        head_sizes = (1, n, n * (n + 1) // 2)
        norms = (self.batch_norm, layer_norm)
        self.trunk = build_mlp(features_dim, net_arch, activation_fn, *norms) if share_trunk else nn.Sequential()
        heads = [
            nn.Linear(latent_dim, size)
            if share_trunk
            else nn.Sequential(build_mlp(features_dim, net_arch, activation_fn, *norms), nn.Linear(latent_dim, size))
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
        self.tril_flat_index: th.Tensor

    def _latent(self, obs: PyTorchObs) -> th.Tensor:
        return self.trunk(self.extract_features(obs, self.features_extractor))

    def squash_mu(self, mu_raw: th.Tensor) -> th.Tensor:
        """
        :param mu_raw: The mu head's output m(x)
        :return: The greedy action in [-1, 1]: tanh(m(x)), or clip(m(x), -1, 1) with ``mu_squash="clip"``
        """
        return th.tanh(mu_raw) if self.mu_squash == "tanh" else mu_raw.clamp(-1.0, 1.0)

    def raw_mu_bound(self, magnitude: float) -> float:
        """
        :param magnitude: A magnitude of the greedy action, in [0, 1)
        :return: The magnitude of m(x) it corresponds to: atanh of it with ``tanh``, itself with ``clip``
        """
        return math.atanh(magnitude) if self.mu_squash == "tanh" else magnitude

    def _mu(self, latent: th.Tensor) -> th.Tensor:
        return self.squash_mu(self.mu_net(latent))

    @staticmethod
    def _advantage(chol: th.Tensor, centre: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        A = -1/2 (u - c)^T L L^T (u - c), computed as -1/2 ||L^T (u - c)||^2: one batched vector-matrix product,
        without building P.

        :param chol: L(x), shape (batch, n, n)
        :param centre: Where the quadratic peaks, shape (batch, n)
        :param actions: Scaled actions u, shape (batch, n)
        :return: A, shape (batch, 1)
        """
        # (u - c)^T L is the row vector (L^T (u - c))^T
        projected = th.bmm((actions - centre).unsqueeze(1), chol).squeeze(1)
        return -0.5 * projected.square().sum(dim=1, keepdim=True)

    def _greedy_value(self, latent: th.Tensor) -> th.Tensor:
        """
        :param latent: Trunk output
        :return: Q(x, mu(x)): V(x) with ``tanh`` (mu and L are not computed), V(x) + A(x, clip(m(x))) with ``clip``
        """
        values = self.value_net(latent)
        if self.mu_squash == "tanh":
            return values
        chol, _ = self._cholesky(latent)
        return self._value_of_clipped_mu(values, chol, self.mu_net(latent))

    def _value_of_clipped_mu(self, values: th.Tensor, chol: th.Tensor, mu_raw: th.Tensor) -> th.Tensor:
        """
        :param values: V(x), shape (batch, 1)
        :param chol: L(x), shape (batch, n, n)
        :param mu_raw: The linear mu head m(x), shape (batch, n)
        :return: Q(x, clip(m(x))) = V(x) + A(x, clip(m(x))) for ``mu_squash="clip"``, shape (batch, 1)
        """
        return values + self._advantage(chol, mu_raw, self.squash_mu(mu_raw))

    def _cholesky(self, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        :param latent: Trunk output (the features themselves when the heads are separate)
        :return: L(x) of shape (batch, n, n) and log diag L(x) of shape (batch, n)
        """
        n = self.action_dim
        entries = self.l_net(latent)
        # Exponentiated diagonal keeps P = L L^T positive definite; the tanh bound keeps exp() finite.
        log_diag = self.max_log_diag * th.tanh(entries[:, :n] / self.max_log_diag)
        values = th.cat((th.exp(log_diag), entries[:, n:]), dim=1)
        flat = values.new_zeros(values.shape[0], n * n).index_copy(1, self.tril_flat_index, values)
        return flat.view(-1, n, n), log_diag

    def value(self, obs: PyTorchObs) -> th.Tensor:
        """
        The state value V(x), without computing mu or L.

        :param obs: Observation
        :return: V(x), shape (batch, 1)
        """
        return self.value_net(self._latent(obs))

    def greedy_value(self, obs: PyTorchObs) -> th.Tensor:
        """
        Q at the action the policy takes, Q(x, mu(x)), the value in the Bellman target: V(x) with ``tanh`` (computed
        without mu or L), Q(x, clip(m(x))) with ``mu_squash="clip"``.

        :param obs: Observation
        :return: Q(x, mu(x)), shape (batch, 1)
        """
        return self._greedy_value(self._latent(obs))

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """
        The greedy action mu(x), in the scaled action space [-1, 1].

        :param obs: Observation
        :return: mu(x), shape (batch, action_dim)
        """
        return self._mu(self._latent(obs))

    def evaluate(self, obs: PyTorchObs, actions: th.Tensor, next_obs: PyTorchObs | None = None) -> NAFOutput:
        """
        Q(x, u) and its parts for scaled actions ``u`` (Gu et al., section 4).

        The quadratic form is computed as A = -1/2 ||L^T (u - c)||^2, which needs one batched vector-matrix product
        instead of building P; c = mu(x), or the unclipped m(x) with ``mu_squash="clip"``.

        :param obs: Observation
        :param actions: Actions in the scaled space [-1, 1], shape (batch, action_dim)
        :param next_obs: Next observations (optional): x and x' then go through the features in one pass, so that in
            training mode batch normalisation normalises both with the same batch statistics (CrossQ, Bhatt et al.
            2024), and ``next_values`` holds Q(x', mu(x')) (see ``greedy_value``)
        :return: Q-values, values, advantages, log det P, the raw mu head (and Q(x', mu(x')) with ``next_obs``)
        """
        batch = actions.shape[0]
        latent = self._latent(obs if next_obs is None else concat_observations(obs, next_obs))
        all_values = self.value_net(latent)
        # With next_obs only the value head needs x' (V(x')), unless mu_squash="clip": Q(x', clip(m(x'))) needs m and L
        # at x' too, so every head runs on the joint batch
        clip_next = next_obs is not None and self.mu_squash == "clip"
        head_latent = latent if clip_next else latent[:batch]
        all_chol, all_log_diag = self._cholesky(head_latent)
        all_mu_raw = self.mu_net(head_latent)
        next_values = None if next_obs is None else all_values[batch:]
        if clip_next:
            next_values = self._value_of_clipped_mu(all_values[batch:], all_chol[batch:], all_mu_raw[batch:])
        values, chol, log_diag, mu_raw = all_values[:batch], all_chol[:batch], all_log_diag[:batch], all_mu_raw[:batch]
        # The quadratic peaks at mu(x) = tanh(m(x)), or at the unclipped m(x) with mu_squash="clip"
        centre = th.tanh(mu_raw) if self.mu_squash == "tanh" else mu_raw
        advantages = self._advantage(chol, centre, actions)
        return NAFOutput(values + advantages, values, advantages, 2.0 * log_diag.sum(dim=1), mu_raw, next_values)

    def mu_and_cholesky(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """
        The greedy action and the Cholesky factor of P.

        :param obs: Observation
        :return: mu(x) of shape (batch, n) and L(x) of shape (batch, n, n)
        """
        latent = self._latent(obs)
        chol, _ = self._cholesky(latent)
        return self._mu(latent), chol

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
                layer_norm=self.layer_norm,
                max_log_diag=self.max_log_diag,
                mu_squash=self.mu_squash,
                features_extractor=self.features_extractor,
            )
        )
        return data


class NAFPolicy(BasePolicy):
    """
    Policy class for NAF: the online NAF network, its target copy and the optimizer.

    With ``n_critics > 1`` the policy holds that many independent NAF networks (and targets), trained on one
    shared Bellman target built from the smallest of their target values (clipped double Q-learning, Fujimoto
    et al. 2018, applied to V'); actions always come from the first network, ``naf_net``.

    :param observation_space: Observation space
    :param action_space: Action space (a bounded ``Box``)
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: Hidden layer widths (default ``[200, 200]``, the paper's size)
    :param activation_fn: Activation function
    :param share_trunk: One MLP feeding the V, mu and L heads (``True``, faster) or one MLP per head
        (``False``, as in the paper)
    :param batch_norm: Normalisation on the input and hidden layers: ``False``, ``True`` (batch normalisation)
        or ``"renorm"`` (batch renormalisation, ``BatchRenorm1d``: once its clips open, training and evaluation agree)
    :param layer_norm: Whether to use layer normalisation after every hidden ``Linear`` instead of batch
        normalisation (with ``batch_norm`` too, the input stays batch-normalised)
    :param max_log_diag: Bound on the log of L's diagonal entries (so P's eigenvalues stay within
        ``exp(+-2 * max_log_diag)`` per diagonal entry and ``exp`` cannot overflow)
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
        (``None``: ``{"fused": True}`` for Adam/AdamW on torch >= 2.4)
    :param n_critics: Number of independent NAF networks (1: the paper; 2: clipped double-V targets)
    :param mu_squash: ``"tanh"`` (the default: mu(x) = tanh(m(x))) or ``"clip"``: a linear m(x) that centres the
        advantage, the policy acting with clip(m(x), -1, 1) and the target using Q'(x', clip(m'(x'))) (see ``NAFNetwork``)
    """

    naf_net: NAFNetwork
    naf_net_target: NAFNetwork
    twin_nets: nn.ModuleList
    twin_nets_target: nn.ModuleList
    action_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        share_trunk: bool = True,
        batch_norm: bool | str = False,
        max_log_diag: float = 5.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        layer_norm: bool = False,
        mu_squash: str = "tanh",
    ):
        if not isinstance(action_space, spaces.Box):
            raise TypeError(f"NAF needs a Box action space, got {action_space}")
        if net_arch is None:
            net_arch = [200, 200]
        if not isinstance(net_arch, list) or not all(isinstance(w, int) and w > 0 for w in net_arch):
            raise ValueError(f"`net_arch` must be a list of positive ints (hidden widths), got {net_arch!r}")
        batch_norm = check_batch_norm(batch_norm)
        for name, flag in (("layer_norm", layer_norm), ("share_trunk", share_trunk)):
            if not isinstance(flag, bool):
                raise TypeError(f"`{name}` must be a bool, got {flag!r}")
        if not max_log_diag > 0:
            raise ValueError(f"`max_log_diag` must be > 0, got {max_log_diag}")
        if isinstance(n_critics, bool) or not isinstance(n_critics, int) or n_critics < 1:
            raise ValueError(f"`n_critics` must be an integer >= 1, got {n_critics!r}")
        mu_squash = check_mu_squash(mu_squash)
        if optimizer_kwargs is None and optimizer_class in (th.optim.Adam, th.optim.AdamW) and _FUSED_ADAM:
            optimizer_kwargs = {"fused": True}
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            normalize_images=normalize_images,
            squash_output=True,
        )
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.share_trunk = share_trunk
        self.batch_norm = batch_norm
        self.layer_norm = layer_norm
        self.max_log_diag = max_log_diag
        self.mu_squash = mu_squash
        self.n_critics = n_critics
        self.net_args = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "net_arch": self.net_arch,
            "activation_fn": self.activation_fn,
            "share_trunk": self.share_trunk,
            "batch_norm": self.batch_norm,
            "layer_norm": self.layer_norm,
            "max_log_diag": self.max_log_diag,
            "mu_squash": mu_squash,
            "normalize_images": normalize_images,
        }
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        """
        Create the networks, their target copies and the optimizer.

        :param lr_schedule: Learning rate schedule, lr_schedule(1) is the initial learning rate
        """
        self.naf_net = self.make_naf_net()
        self.naf_net_target = self.make_naf_net()
        self.naf_net_target.load_state_dict(self.naf_net.state_dict())
        # The other networks of clipped double-V (none with n_critics=1, so the state dict keys stay the same)
        self.twin_nets = nn.ModuleList(self.make_naf_net() for _ in range(self.n_critics - 1))
        self.twin_nets_target = nn.ModuleList(self.make_naf_net() for _ in range(self.n_critics - 1))
        self.twin_nets_target.load_state_dict(self.twin_nets.state_dict())
        for net in self.target_nets():
            net.set_training_mode(False)

        # Setup optimizer with initial learning rate
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            [param for net in self.online_nets() for param in net.parameters()],
            lr=lr_schedule(1),
            **self.optimizer_kwargs,
        )

    def online_nets(self) -> list[NAFNetwork]:
        """
        :return: The trained networks: ``naf_net`` first, then the ``twin_nets``
        """
        return [self.naf_net, *self.twin_nets]  # type: ignore[list-item]

    def target_nets(self) -> list[NAFNetwork]:
        """
        :return: Their target copies, in the same order
        """
        return [self.naf_net_target, *self.twin_nets_target]  # type: ignore[list-item]

    def make_naf_net(self) -> NAFNetwork:
        """
        Build one NAF network, with its own features extractor.

        :return: A new ``NAFNetwork`` on the policy's device
        """
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return NAFNetwork(**net_args).to(self.device)

    def forward(self, obs: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        """
        :param obs: Observation
        :param deterministic: Unused, the greedy action mu(x) is returned
        :return: mu(x) in the scaled action space [-1, 1]
        """
        return self._predict(obs, deterministic=deterministic)

    def _predict(self, obs: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self.naf_net._predict(obs, deterministic=deterministic)

    def explore(self, obs: PyTorchObs, noise_scale: float) -> th.Tensor:
        """
        NAF-P exploration (Gu et al., section 4): sample u ~ N(mu(x), c P(x)^-1), clipped to [-1, 1].

        With P = L L^T, P^-1 = L^-T L^-1, so ``sqrt(c) L^-T eps`` with ``eps ~ N(0, I)`` has covariance
        ``c P^-1``; it costs one triangular solve. Noise is large along directions where the learned Q is flat.

        :param obs: Observation (already a tensor)
        :param noise_scale: The scale c of the covariance
        :return: Noisy scaled actions, shape (batch, action_dim)
        """
        mu, chol = self.naf_net.mu_and_cholesky(obs)
        eps = th.randn_like(mu).unsqueeze(-1)
        noise = th.linalg.solve_triangular(chol.transpose(1, 2), eps, upper=True).squeeze(-1)
        return (mu + noise_scale**0.5 * noise).clamp(-1.0, 1.0)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_args["net_arch"],
                activation_fn=self.net_args["activation_fn"],
                share_trunk=self.net_args["share_trunk"],
                batch_norm=self.net_args["batch_norm"],
                layer_norm=self.net_args["layer_norm"],
                max_log_diag=self.net_args["max_log_diag"],
                mu_squash=self.net_args["mu_squash"],
                n_critics=self.n_critics,
                lr_schedule=self._dummy_schedule,  # dummy lr schedule, not needed for loading policy alone
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
            )
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        """
        Put the policy in either training or evaluation mode (affects batch normalisation).
        The target network always stays in evaluation mode.

        :param mode: if true, set to training mode, else set to evaluation mode
        """
        for net in self.online_nets():
            net.set_training_mode(mode)
        self.training = mode


MlpPolicy = NAFPolicy


class MultiInputPolicy(NAFPolicy):
    """
    Policy class for NAF when using dict observations as input.

    :param observation_space: Observation space (a ``Dict``)
    :param action_space: Action space (a bounded ``Box``)
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: Hidden layer widths
    :param activation_fn: Activation function
    :param share_trunk: One MLP feeding the three heads (``True``) or one MLP per head (``False``)
    :param batch_norm: Normalisation on the input and hidden layers: ``False``, ``True`` (batch normalisation)
        or ``"renorm"`` (batch renormalisation, ``BatchRenorm1d``: once its clips open, training and evaluation agree)
    :param layer_norm: Whether to use layer normalisation on the hidden layers (instead of batch normalisation there)
    :param max_log_diag: Bound on the log of L's diagonal entries
    :param features_extractor_class: Features extractor to use (``CombinedExtractor`` by default)
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param n_critics: Number of independent NAF networks (2: clipped double-V targets)
    :param mu_squash: ``"tanh"`` (the default) or ``"clip"`` (see ``NAFPolicy``)
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        share_trunk: bool = True,
        batch_norm: bool | str = False,
        max_log_diag: float = 5.0,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        layer_norm: bool = False,
        mu_squash: str = "tanh",
    ):
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            share_trunk,
            batch_norm,
            max_log_diag,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
            n_critics,
            layer_norm,
            mu_squash,
        )
