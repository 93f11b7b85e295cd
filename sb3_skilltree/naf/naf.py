"""Normalized Advantage Functions (NAF) as a Stable-Baselines3 off-policy algorithm."""

import functools
import math
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import get_parameters_by_name
from torch.nn import functional as F

from sb3_skilltree.common.buffers import GatherReplayBuffer
from sb3_skilltree.naf.checks import check_action_space, check_hyperparameters
from sb3_skilltree.naf.network import REMOVED_OPTIONS, NAFNetwork, drop_removed_options, removed_option_error
from sb3_skilltree.naf.policies import MlpPolicy, MultiInputPolicy, NAFPolicy

SelfNAF = TypeVar("SelfNAF", bound="NAF")

#: ``|mu|`` above this counts as saturated in ``train/mu_saturated`` (tanh's slope there is below 0.02)
MU_SATURATION = 0.99
#: The ``NAFOutput`` fields whose minibatch means ``train()`` logs (with ``mu``'s saturated share)
STAT_FIELDS = ("values", "advantages", "log_det", "mu")


class NAF(OffPolicyAlgorithm):
    """
    Normalized Advantage Functions (NAF), continuous Q-learning with a quadratic advantage.

    Q(x, u) = V(x) - 1/2 (u - mu(x))^T P(x) (u - mu(x)) with P = L L^T, so the greedy action is mu(x)
    in closed form and one network is trained by regression on y = r + gamma V'(x').

    Paper: Gu, Lillicrap, Sutskever, Levine, "Continuous Deep Q-Learning with Model-based Acceleration",
    ICML 2016, https://arxiv.org/abs/1603.00748 (Algorithm 1, section 4).

    :param policy: The policy model to use (MlpPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: Learning rate for the Adam optimizer, it can be a function
        of the current progress remaining (from 1 to 0)
    :param buffer_size: Size of the replay buffer
    :param learning_starts: How many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: The soft update coefficient of the target network ("Polyak update", in (0, 1])
    :param gamma: The discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (the paper's I, updates per env
        step when ``train_freq=1``). ``-1`` means as many gradient steps as env steps done during the rollout.
    :param action_noise: The action noise type (None by default), e.g. ``NormalActionNoise`` or
        ``OrnsteinUhlenbeckActionNoise``; added to the (scaled) action, also on top of NAF-P noise.
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``: ``GatherReplayBuffer`` (SB3's ``ReplayBuffer`` samples, bit for bit, with fewer copies) when
        ``n_steps=1`` and the observations are not a ``Dict``, else SB3's choice.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
        at a cost of more complexity.
    :param n_steps: When n_steps > 1, uses n-step returns (with the NStepReplayBuffer), Box observations only.
    :param exploration_noise: ``None`` (only ``action_noise``) or ``"P"``: the paper's NAF-P exploration,
        actions drawn from N(mu(x), c P(x)^-1) so that noise follows the learned curvature of Q.
    :param exploration_noise_scale: The scale c of the NAF-P covariance (>= 0)
    :param loss_type: ``"mse"`` (the paper) or ``"huber"`` (smooth L1) regression loss on the Bellman target
    :param max_grad_norm: The maximum value for the gradient clipping (if None, no clipping)
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: The log location for tensorboard (if None, no logging)
    :param policy_kwargs: Additional arguments to be passed to the policy on creation (``net_arch``, ``share_trunk``,
        ``batch_norm``, ``batch_norm_input``, ``max_log_diag``, ``n_critics``, ``activation_fn``, ``optimizer_kwargs``,
        ...; see ``NAFPolicy``)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
        Setting it to auto, the code will be run on the GPU if possible.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: NAFPolicy
    naf_net: NAFNetwork
    naf_net_target: NAFNetwork

    def __init__(
        self,
        policy: str | type[NAFPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,  # 1e6
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        exploration_noise: str | None = None,
        exploration_noise_scale: float = 0.1,
        loss_type: str = "mse",
        max_grad_norm: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        ints = check_hyperparameters(
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            gradient_steps=gradient_steps,
            n_steps=n_steps,
            exploration_noise=exploration_noise,
            exploration_noise_scale=exploration_noise_scale,
            loss_type=loss_type,
            max_grad_norm=max_grad_norm,
        )
        buffer_size, batch_size, learning_starts = ints["buffer_size"], ints["batch_size"], ints["learning_starts"]
        gradient_steps, n_steps = ints["gradient_steps"], ints["n_steps"]
        removed = sorted(REMOVED_OPTIONS.keys() & set(policy_kwargs or {}))
        if policy_kwargs is not None and removed:
            raise removed_option_error(removed[0], policy_kwargs[removed[0]])
        self._check_policy_class(policy)
        if env is not None:
            # Make the env here (instead of in BaseAlgorithm) to raise a clear error on an unsupported action space
            env = maybe_make_env(env, verbose)
            check_action_space(env.action_space)

        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            supported_action_spaces=(spaces.Box,),
            support_multi_env=True,
        )

        self.exploration_noise = exploration_noise
        self.exploration_noise_scale = float(exploration_noise_scale)
        self.loss_type = loss_type
        self.max_grad_norm = max_grad_norm

        if _init_setup_model:
            self._setup_model()

    @classmethod
    def _check_policy_class(cls, policy: str | type[BasePolicy]) -> None:
        """
        :param policy: A policy alias or class
        :raises TypeError: if the class is not a ``NAFPolicy``, e.g. when loading a file saved by another algorithm
        """
        if isinstance(policy, str):
            if policy not in cls.policy_aliases:
                raise ValueError(f"Unknown NAF policy {policy!r}, use one of {sorted(cls.policy_aliases)}")
        elif not (isinstance(policy, type) and issubclass(policy, NAFPolicy)):
            name = getattr(policy, "__qualname__", repr(policy))
            raise TypeError(
                f"NAF needs a NAFPolicy subclass, got {name} (from {getattr(policy, '__module__', '?')}). "
                "If you are calling NAF.load(), the file was saved by another algorithm: load it with that class."
            )

    def _setup_model(self) -> None:
        self._check_policy_class(self.policy_class)
        # A file saved before 0.1.0 holds the removed options: those at their neutral value are dropped (the model
        # behaves as it did), any other is refused, naming it
        self.policy_kwargs = drop_removed_options(self.policy_kwargs)
        removed = {name: self.__dict__.pop(name) for name in REMOVED_OPTIONS if name in self.__dict__}
        drop_removed_options(removed)
        # The minibatches SB3's ReplayBuffer would sample, gathered faster; n-step returns and Dict observations keep
        # SB3's own buffers
        if self.replay_buffer_class is None and self.n_steps == 1 and not isinstance(self.observation_space, spaces.Dict):
            self.replay_buffer_class = GatherReplayBuffer
        super()._setup_model()
        self._create_aliases()
        # Copy running stats, see https://github.com/DLR-RM/stable-baselines3/issues/996
        online, target = self.policy.online_nets(), self.policy.target_nets()
        self.batch_norm_stats = [stat for net in online for stat in get_parameters_by_name(net, ["running_"])]
        self.batch_norm_stats_target = [stat for net in target for stat in get_parameters_by_name(net, ["running_"])]
        # Flat parameter lists (all networks with n_critics > 1) for the fused Polyak update (one ``_foreach_lerp_``)
        self._online_params: list[th.Tensor] = [param for net in online for param in net.parameters()]
        self._target_params: list[th.Tensor] = [param for net in target for param in net.parameters()]

    def _create_aliases(self) -> None:
        self.naf_net = self.policy.naf_net
        self.naf_net_target = self.policy.naf_net_target

    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Exploration: uniform random actions before ``learning_starts``, then mu(x) plus ``action_noise``,
        or with ``exploration_noise="P"`` a draw from N(mu(x), c P(x)^-1) (NAF-P, Gu et al. section 4).

        :param learning_starts: Number of steps before learning for the warm-up phase.
        :param action_noise: Action noise added to the scaled action (optional)
        :param n_envs: Number of environments
        :return: The action for the environment and the scaled action stored in the replay buffer
        """
        if self.exploration_noise != "P" or self.num_timesteps < learning_starts:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        assert self._last_obs is not None, "self._last_obs was not set"
        self.policy.set_training_mode(False)
        obs_tensor, _ = self.policy.obs_to_tensor(self._last_obs)
        with th.no_grad():
            scaled = self.policy.explore(obs_tensor, self.exploration_noise_scale)
        scaled_action = scaled.cpu().numpy().reshape((-1, *self.policy.action_space.shape))
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        return self.policy.unscale_action(scaled_action), scaled_action

    def _regression_loss(self, q_values: th.Tensor, target_q_values: th.Tensor) -> th.Tensor:
        if self.loss_type == "huber":
            return F.smooth_l1_loss(q_values, target_q_values)
        return F.mse_loss(q_values, target_q_values)

    def _raise_non_finite_loss(self, loss: float, step: int) -> None:
        """
        :param loss: The non-finite loss value
        :param step: Index of the gradient step within the current ``train()`` call
        :raises RuntimeError: always, naming the update step
        """
        raise RuntimeError(
            f"NAF: non-finite loss ({loss}) at update step {self._n_updates + step + 1} "
            f"(num_timesteps={self.num_timesteps}); training stopped before the optimizer step, so the weights "
            "are those of the previous update. Check the rewards and observations for NaN/inf, lower the learning rate, "
            "set `max_grad_norm` or use loss_type='huber'."
        )

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """
        Algorithm 1 of Gu et al. (the inner loop over I updates): regress Q(x, u) on y = r + gamma V'(x').

        :param gradient_steps: Number of updates (the paper's I with ``train_freq=1``)
        :param batch_size: Minibatch size N
        """
        # Switch to train mode (this affects batch norm)
        self.policy.set_training_mode(True)
        # Update learning rate according to lr schedule
        self._update_learning_rate(self.policy.optimizer)

        if gradient_steps < 1:  # SB3 calls train() only with updates to do; nothing to do or log otherwise
            return
        # The logged outputs of the minibatches stay on the device (detached); their statistics are computed after the loop
        losses: list[float] = []
        batch_stats: list[tuple[th.Tensor, ...]] = []
        # NAF's default buffer draws the call's minibatches as many ``sample`` calls would and gathers them together
        # (unless its sampling was replaced, by a subclass or on the instance)
        buffer = self.replay_buffer
        batched = (
            isinstance(buffer, GatherReplayBuffer)
            and type(buffer).sample is ReplayBuffer.sample
            and type(buffer)._get_samples is GatherReplayBuffer._get_samples
            and "sample" not in vars(buffer)
        )
        batches = buffer.sample_batches(gradient_steps, batch_size, env=self._vec_normalize_env) if batched else None  # type: ignore[union-attr]
        for step in range(gradient_steps):
            # Sample a random minibatch of N transitions from R (Algorithm 1)
            if batches is not None:
                replay_data = next(batches)
            else:
                replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            # Eq. 2-3: Q(x, u) = A(x, u) + V(x), A(x, u) = -1/2 (u - mu(x))^T P(x) (u - mu(x)), P(x) = L(x) L(x)^T,
            # for the network that acts and for every twin (n_critics > 1)
            outputs = [net.evaluate(replay_data.observations, replay_data.actions) for net in self.policy.online_nets()]
            output = outputs[0]

            with th.no_grad():
                # y_i = r_i + gamma V'(x_{i+1} | theta^Q') (Algorithm 1): max_u Q'(x', u) = V'(x'), as the advantage
                # is <= 0 and 0 at u = mu'(x'), so only the target network's value head runs
                next_values_per_net = [target.value(replay_data.next_observations) for target in self.policy.target_nets()]
                # Clipped double-V (n_critics > 1): the smallest next value, against overestimation (TD3's fix)
                next_values = functools.reduce(th.minimum, next_values_per_net)
                target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_values
            # L = 1/N sum_i (y_i - Q(x_i, u_i | theta^Q))^2 (Algorithm 1), or its Huber version; every twin network
            # regresses on the same target
            loss = self._regression_loss(output.q_values, target_q_values)
            for twin_output in outputs[1:]:
                loss = loss + self._regression_loss(twin_output.q_values, target_q_values)

            # A non-finite loss stops training before it reaches the weights (one 1-element host read per update)
            loss_value = loss.item()
            if not math.isfinite(loss_value):
                self._raise_non_finite_loss(loss_value, step)

            # Update theta^Q by minimizing the loss
            self.policy.optimizer.zero_grad()
            loss.backward()
            if self.max_grad_norm is not None:
                th.nn.utils.clip_grad_norm_(self._online_params, self.max_grad_norm)
            self.policy.optimizer.step()

            # Update the target network: theta^Q' <- tau theta^Q + (1 - tau) theta^Q' (Algorithm 1)
            with th.no_grad():
                th._foreach_lerp_(self._target_params, self._online_params, self.tau)
                # Copy running stats (batch norm: tau = 1, as in https://github.com/DLR-RM/stable-baselines3/issues/996)
                if self.batch_norm_stats:
                    th._foreach_copy_(self.batch_norm_stats_target, self.batch_norm_stats)

            losses.append(loss_value)
            batch_stats.append(tuple(getattr(output, key).detach() for key in STAT_FIELDS))

        # The logged statistics of the whole call, from its minibatches together: a few ops per call, not per update
        self._n_updates += gradient_steps
        with th.no_grad():
            values, advantages, log_dets, mus = (th.cat(field) for field in zip(*batch_stats, strict=True))
            stats = th.stack(
                (values.mean(), advantages.mean(), log_dets.mean(), (mus.abs() > MU_SATURATION).float().mean())
            ).cpu()
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))
        for name, stat in zip(("value_mean", "advantage_mean", "log_det_P", "mu_saturated"), stats.tolist(), strict=True):
            self.logger.record(f"train/{name}", stat)

    def learn(
        self: SelfNAF,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "NAF",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfNAF:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "naf_net",
            "naf_net_target",
            "batch_norm_stats",
            "batch_norm_stats_target",
            "_online_params",
            "_target_params",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "policy.optimizer"]
        return state_dicts, []
