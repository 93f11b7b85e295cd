"""From a node spec to a model: the one place that turns a :class:`~sb3_skilltree.tree.spec.NodeSpec` into an
algorithm class, a policy and constructor kwargs, and a meta-controller's env into SMDP options.

``train-tree``, the experiments and the demo all build their models here, so a skill trained by any of them sees
the same hyperparameters for the same spec.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_skilltree.common.algorithms import algorithm_class
from sb3_skilltree.hyperparams import HyperparameterError, Wrappers, entry_kwargs, wrap_env, zoo_entry
from sb3_skilltree.options import OptionsWrapper, Skill, SMDPReplayBuffer, load_skill, make_termination
from sb3_skilltree.tree.nodes import NodeSpec


class LowLevelStepCounter(gym.Wrapper):
    """Counts the low-level env steps taken through it (the budget a tree spends)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = 0

    def step(self, action: Any) -> Any:
        self.steps += 1
        return self.env.step(action)


class ModelSetup(NamedTuple):
    """What a node's hyperparameters make of it.

    :param algorithm: the algorithm class
    :param policy: the policy alias (``"MlpPolicy"``)
    :param kwargs: the constructor kwargs
    :param wrappers: the zoo entry's ``env_wrapper`` (allow-listed classes and their kwargs), applied outside
        ``Monitor`` by :meth:`wrap`
    """

    algorithm: type[BaseAlgorithm]
    policy: str
    kwargs: dict[str, Any]
    wrappers: Wrappers

    def wrap(self, env: gym.Env) -> gym.Env:
        """``env`` inside the entry's ``env_wrapper`` (itself when there is none)."""
        return wrap_env(env, self.wrappers)


def node_setup(node: NodeSpec, n_actions: int | None) -> ModelSetup:
    """The node's algorithm class, policy alias, constructor kwargs and env wrappers: its zoo file's entry for its course
    (else the file's ``default``) with its ``overrides`` replacing the entry's keys (constructor kwargs, or the zoo's
    ``noise_type``/``noise_std``).

    :param node: a trained node (not a pretrained one)
    :param n_actions: the action dimension, for a zoo entry's ``noise_type`` (None for a meta-controller)
    :raises HyperparameterError: a key the algorithm does not accept, naming the file, the key and the allowed keys
    """
    algorithm = algorithm_class(node.algorithm)
    entry = zoo_entry(node.hyperparams, node.course) if node.hyperparams is not None else {}
    where = f"{node.hyperparams or 'no hyperparameter file'}: [{node.course}] with node {node.name!r}'s overrides"
    if "noise_std" in node.overrides and "noise_type" not in {**entry, **node.overrides}:
        raise HyperparameterError(f"{where}: noise_std needs a noise_type (the entry has none); add noise_type: normal")
    # A copy: SB3 constructors write into policy_kwargs (DDPG sets n_critics), and specs may share override dicts.
    kwargs, zoo = entry_kwargs(algorithm, {**entry, **copy.deepcopy(node.overrides)}, where, n_actions=n_actions)
    return ModelSetup(algorithm, str(zoo.get("policy", "MlpPolicy")), kwargs, zoo.get("env_wrapper", []))


def smdp_options(
    env: gym.Env,
    children: Sequence[Skill],
    option_steps: int,
    kwargs: dict[str, Any],
    include_last_skill: bool = False,
    observation_extras: Sequence[str] = (),
) -> tuple[OptionsWrapper, dict[str, Any]]:
    """The options env of a meta-controller and its DQN kwargs with SMDP-exact targets (h-DQN eq. 5).

    The options' discounted rewards and the buffer's gamma^N use the DQN's own ``gamma``.

    :param env: the low-level course env
    :param children: the frozen skills to choose from
    :param option_steps: low-level steps per meta-step
    :param kwargs: the DQN's constructor kwargs (:func:`node_setup`'s)
    :param include_last_skill: append a one-hot of the last skill to the observation
    :param observation_extras: info keys appended to the observation
    :return: the :class:`~sb3_skilltree.options.OptionsWrapper` and the kwargs with ``gamma``, ``replay_buffer_class``
        (:class:`~sb3_skilltree.options.SMDPReplayBuffer`) and its ``gamma`` set
    """
    gamma = float(kwargs.get("gamma", 0.99))
    options = OptionsWrapper(
        env,
        list(children),
        option_steps=option_steps,
        gamma=gamma,
        include_last_skill=include_last_skill,
        observation_extras=observation_extras,
    )
    return options, {
        **kwargs,
        "gamma": gamma,
        "replay_buffer_class": SMDPReplayBuffer,
        "replay_buffer_kwargs": {"gamma": gamma},
    }


def load_pretrained(node: NodeSpec) -> Skill:
    """A pretrained node's skill as the node runs it: the file's networks with the node's ``max_steps`` (the file's
    when the spec leaves it out) and its termination condition, when it sets one, over the one the file stores.

    :param node: a pretrained node
    :raises ValueError: the node trains (it has no skill file)
    """
    if node.pretrained is None:
        raise ValueError(f"node {node.name!r} is not pretrained: it has no skill file to load")
    skill = load_skill(node.pretrained)
    skill.max_steps = node.max_steps
    if node.termination is not None:
        skill.termination = make_termination(node.termination)
    return skill


def node_training(node: NodeSpec, env: gym.Env, children: Sequence[Skill]) -> tuple[ModelSetup, gym.Env]:
    """What a node trains on: a leaf on ``env`` itself, a meta-controller on SMDP options over ``children``.

    :param node: a trained node (not a pretrained one)
    :param env: its course (with whatever the caller wraps it in: a step counter, a run-up)
    :param children: the frozen child skills (meta-controllers only), in ``node.children`` order
    :return: the node's :func:`node_setup` (a meta-controller's kwargs extended by :func:`smdp_options`) and the env the
        model trains on (``env``, or the :class:`~sb3_skilltree.options.OptionsWrapper` over it)
    """
    if node.is_leaf:
        return node_setup(node, n_actions=int(np.prod(env.action_space.shape))), env  # type: ignore[arg-type]
    setup = node_setup(node, n_actions=None)
    options, kwargs = smdp_options(
        env, children, node.option_steps, setup.kwargs, node.include_last_skill, node.observation_extras
    )
    return setup._replace(kwargs=kwargs), options
