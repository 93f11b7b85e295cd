"""Policies for Normalized Advantage Functions (NAF, Gu et al. 2016, arXiv:1603.00748): online and target networks."""

from typing import Any, TypeVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.common.utils import get_device
from torch import nn

from sb3_skilltree.common.checks import check_int, check_number
from sb3_skilltree.naf.network import (
    NAFNetwork,
    check_batch_norm_input,
    check_flag,
    drop_removed_options,
)

SelfNAFPolicy = TypeVar("SelfNAFPolicy", bound="NAFPolicy")

# Adam's fused kernel (one call for the whole step, ~10% faster NAF updates on CPU) exists on CPU from torch 2.4
_FUSED_ADAM = tuple(int(part) for part in th.__version__.split(".")[:2]) >= (2, 4)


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
    :param batch_norm: Whether to use batch normalisation on the input and hidden layers (as in the paper)
    :param max_log_diag: Bound on the log of L's diagonal entries (so P's eigenvalues stay within
        ``exp(+-2 * max_log_diag)`` per diagonal entry and ``exp`` cannot overflow)
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
        (``None``: ``{"fused": True}`` for Adam/AdamW on torch >= 2.4)
    :param n_critics: Number of independent NAF networks (1: the paper; 2: clipped double-V targets)
    :param batch_norm_input: With ``batch_norm``, whether the observation is normalised too (as in the paper); off,
        only the hidden layers are, so that a feature constant in training (a flat course's terrain scan, variance 0)
        is not amplified ~300-fold by the normaliser's ``eps`` once it varies (docs/naf.md, "On the courses")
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
        batch_norm: bool = False,
        max_log_diag: float = 5.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        batch_norm_input: bool = True,
    ):
        if not isinstance(action_space, spaces.Box):
            raise TypeError(f"NAF needs a Box action space, got {action_space}")
        if net_arch is None:
            net_arch = [200, 200]
        if not isinstance(net_arch, list):
            raise TypeError(f"net_arch must be a list of positive ints (hidden widths), got {net_arch!r}")
        for i, width in enumerate(net_arch):
            check_int(f"net_arch[{i}]", width, 1)
        check_flag("batch_norm", batch_norm)
        check_batch_norm_input(batch_norm_input, batch_norm)
        check_flag("share_trunk", share_trunk)
        check_number("max_log_diag", max_log_diag, 0.0, low_open=True)
        check_int("n_critics", n_critics, 1)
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
        self.batch_norm_input = batch_norm_input
        self.max_log_diag = max_log_diag
        self.n_critics = n_critics
        self.net_args = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "net_arch": self.net_arch,
            "activation_fn": self.activation_fn,
            "share_trunk": self.share_trunk,
            "batch_norm": self.batch_norm,
            "batch_norm_input": self.batch_norm_input,
            "max_log_diag": self.max_log_diag,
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
                batch_norm_input=self.net_args["batch_norm_input"],
                max_log_diag=self.net_args["max_log_diag"],
                n_critics=self.n_critics,
                lr_schedule=self._dummy_schedule,  # dummy lr schedule, not needed for loading policy alone
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
            )
        )
        return data

    @classmethod
    def load(cls: type[SelfNAFPolicy], path: str, device: th.device | str = "auto") -> SelfNAFPolicy:
        """
        Load a policy saved with ``policy.save(path)``; a policy saved before 0.1.0 with a removed option set is
        refused, naming it (see ``REMOVED_OPTIONS``).

        :param path: The file
        :param device: Device on which the policy should be loaded
        :return: The policy
        """
        device = get_device(device)
        # weights_only=False, as in SB3: the constructor arguments hold gymnasium spaces and classes
        saved_variables = th.load(path, map_location=device, weights_only=False)
        model = cls(**drop_removed_options(saved_variables["data"]))
        model.load_state_dict(saved_variables["state_dict"])
        model.to(device)
        return model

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
    :param batch_norm: Whether to use batch normalisation on the input and hidden layers
    :param max_log_diag: Bound on the log of L's diagonal entries
    :param features_extractor_class: Features extractor to use (``CombinedExtractor`` by default)
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param n_critics: Number of independent NAF networks (2: clipped double-V targets)
    :param batch_norm_input: With ``batch_norm``, whether the observation is normalised too (as in the paper); off,
        only the hidden layers are, so that a feature constant in training (a flat course's terrain scan, variance 0)
        is not amplified ~300-fold by the normaliser's ``eps`` once it varies (docs/naf.md, "On the courses")
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        share_trunk: bool = True,
        batch_norm: bool = False,
        max_log_diag: float = 5.0,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        batch_norm_input: bool = True,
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
            batch_norm_input,
        )
