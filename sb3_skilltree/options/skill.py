"""Frozen skills: trained SB3 models (or meta-controllers over other skills) used as options."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.utils import is_vectorized_observation
from stable_baselines3.common.vec_env import VecNormalize

from sb3_skilltree.common.algorithms import infer_algorithm
from sb3_skilltree.common.checks import check_int
from sb3_skilltree.options.meta_state import NONE, MetaState
from sb3_skilltree.options.normalization import ObsNormalization, as_normalization
from sb3_skilltree.options.observations import check_extras, meta_observation_space, one_hot_rows
from sb3_skilltree.options.skill_batch import SkillBatch
from sb3_skilltree.options.terminations import OptionContext, Termination, make_termination

#: A termination predicate in code: called with the observation and the ``info`` of each low-level step.
TerminationFn = Callable[[Any, dict[str, Any]], bool]
#: What ``Skill(termination=...)`` takes: a registered condition, its name or mapping, or a predicate in code.
TerminationSpec = Termination | str | Mapping[str, Any] | TerminationFn


class Skill(SkillBatch):
    """
    A frozen SB3 model used as an option: it acts with ``predict(deterministic=True)`` under ``torch.no_grad``
    and is never updated (training mode off, every parameter ``requires_grad_(False)``; the model passed in is
    frozen in place).

    A skill with ``children`` is a meta-skill (a trained meta-controller over an ``OptionsWrapper``): when it acts
    it picks a child with its model, runs that child until the child's termination condition fires or
    ``min(child.max_steps, option_steps)`` steps pass, then picks again. ``reset()`` clears that state. On a batch
    of observations (a VecEnv's) it keeps that state per env, and ``episode_start`` resets the envs it marks, so
    SB3's ``evaluate_policy`` works with several envs. Conditions are checked in :meth:`observe`, which whoever
    runs the skill calls after each low-level step with what the env returned (``OptionsWrapper``, the
    evaluation, the demo and videos do; with SB3's ``evaluate_policy``, pass ``callback=observe_callback(skill)``).

    :param model: A trained SB3 algorithm (DDPG, TD3, SAC, NAF, DQN, ...) or its policy
    :param name: Name of the skill (reported in the OptionsWrapper's ``info["skill"]``)
    :param max_steps: Most low-level steps one invocation of the skill runs for
    :param termination: When the skill's option ends early: a registered condition (a
        :class:`~sb3_skilltree.options.terminations.Termination`, its name, or ``{"name": ..., **parameters}``),
        which skill files store by name, or a predicate ``termination(obs, info) -> bool`` in code, which they do
        not (pass it again to ``load_skill``). Checked after each low-level step by whoever runs the skill.
    :param normalization: Observation statistics applied to the model's input (``ObsNormalization`` or a mapping
        with ``mean``, ``var``, ``clip_obs``, ``epsilon``), e.g. from the VecNormalize it was trained under
    :param children: For a meta-skill: the skills (or plain SB3 models) its model chooses among, in action order
    :param option_steps: For a meta-skill: the ``option_steps`` of the OptionsWrapper it was trained on
    :param include_last_skill: For a meta-skill: whether its model sees a one-hot of the child that ran last
        (``OptionsWrapper(include_last_skill=True)``)
    :param observation_extras: For a meta-skill: the info keys its model sees after the observation
        (``OptionsWrapper(observation_extras=...)``), read from the last info :meth:`observe` was given (after each
        step, and after the reset: ``evaluation.rollout`` does so; SB3's ``evaluate_policy`` cannot)
    :param algorithm: Name of the algorithm that trained the model; inferred when None
    :param metadata: Free-form JSON-able facts about the skill (training command, seed, ...), kept in skill files
    """

    def __init__(
        self,
        model: BaseAlgorithm | BasePolicy,
        name: str,
        max_steps: int,
        termination: TerminationSpec | None = None,
        *,
        normalization: ObsNormalization | Mapping[str, Any] | None = None,
        children: Sequence[Skill | BaseAlgorithm | BasePolicy] | None = None,
        option_steps: int | None = None,
        include_last_skill: bool = False,
        observation_extras: Sequence[str] = (),
        algorithm: str | None = None,
        metadata: Mapping[str, Any] | None = None,
    ):
        if isinstance(model, BaseAlgorithm):
            policy = model.policy
            algorithm = algorithm or type(model).__name__
        elif isinstance(model, BasePolicy):
            policy = model
            algorithm = algorithm or infer_algorithm(model)
        else:
            raise TypeError(f"Skill model must be an SB3 algorithm or policy, got {type(model).__name__}")
        if not isinstance(name, str) or not name:
            raise ValueError(f"Skill name must be a non-empty string, got {name!r}")
        if isinstance(termination, str | Mapping):
            try:
                termination = make_termination(termination)
            except (TypeError, ValueError) as error:
                raise type(error)(f"Skill {name!r}: {error}") from None
        elif termination is not None and not callable(termination):
            raise TypeError(
                f"Skill {name!r}: termination must be a registered condition (a Termination, its name or a mapping) "
                f"or a callable (obs, info) -> bool, got {type(termination).__name__}"
            )
        self.termination: Termination | TerminationFn | None = termination
        self.model = model
        self.policy = policy
        self.name = name
        self.max_steps = check_int(f"Skill {name!r} max_steps", max_steps)
        self.algorithm = algorithm
        self.normalization = as_normalization(normalization)
        self.metadata: dict[str, Any] = dict(metadata or {})
        self._state = MetaState()
        self._freeze()

        self.children: tuple[Skill, ...] | None = None
        self.option_steps: int | None = None
        self.include_last_skill = bool(include_last_skill)
        self.observation_extras = check_extras(observation_extras)
        model_space = policy.observation_space
        if children is None:
            if option_steps is not None or include_last_skill or self.observation_extras:
                raise ValueError(
                    f"Skill {name!r}: option_steps/include_last_skill/observation_extras only apply to a skill with children"
                )
            self.observation_space: spaces.Space = model_space
            self.action_space: spaces.Space = policy.action_space
        else:
            self._init_children(children, option_steps)
        if self.normalization is not None and isinstance(model_space, spaces.Box):
            if self.normalization.mean.shape != model_space.shape:
                raise ValueError(
                    f"Skill {name!r}: normalisation statistics have shape {self.normalization.mean.shape}, "
                    f"the model's observations have shape {model_space.shape}"
                )
        self.reset()

    def _freeze(self) -> None:
        self.policy.set_training_mode(False)
        for param in self.policy.parameters():
            param.requires_grad_(False)

    def _init_children(self, children: Sequence[Skill | BaseAlgorithm | BasePolicy], option_steps: int | None) -> None:
        if option_steps is None:
            raise ValueError(f"Meta-skill {self.name!r} needs option_steps (the OptionsWrapper's) along with its children")
        self.option_steps = check_int(f"Meta-skill {self.name!r} option_steps", option_steps)
        if len(children) == 0:
            raise ValueError(f"Meta-skill {self.name!r} needs at least one child skill")
        kids = tuple(as_skill(child, i, self.option_steps) for i, child in enumerate(children))
        first = kids[0]
        for kid in kids[1:]:
            if kid.observation_space != first.observation_space or kid.action_space != first.action_space:
                raise ValueError(
                    f"Meta-skill {self.name!r}: child {kid.name!r} has spaces {kid.observation_space} -> {kid.action_space}, "
                    f"child {first.name!r} has {first.observation_space} -> {first.action_space}"
                )
        expected_obs = meta_observation_space(
            first.observation_space, len(kids), self.include_last_skill, self.observation_extras
        )
        if self.policy.observation_space != expected_obs:
            raise ValueError(
                f"Meta-skill {self.name!r}: its model observes {self.policy.observation_space}, but its children "
                f"(include_last_skill={self.include_last_skill}, observation_extras={list(self.observation_extras)}) "
                f"give {expected_obs}"
            )
        if self.policy.action_space != spaces.Discrete(len(kids)):
            raise ValueError(
                f"Meta-skill {self.name!r}: its model's action space is {self.policy.action_space}, "
                f"but it has {len(kids)} children (needs Discrete({len(kids)}))"
            )
        self.children = kids
        self.observation_space = first.observation_space
        self.action_space = first.action_space
        self._child_limits = np.array([option_limit(kid, self.option_steps) for kid in kids], dtype=np.int64)
        self._one_hots = one_hot_rows(len(kids), self.policy.observation_space.dtype)

    @classmethod
    def from_vec_normalize(
        cls,
        model: BaseAlgorithm | BasePolicy,
        vec_normalize: VecNormalize,
        name: str,
        max_steps: int,
        termination: TerminationSpec | None = None,
        **kwargs: Any,
    ) -> Skill:
        """
        Build a skill whose model was trained under ``VecNormalize``: its observation statistics travel with it.

        :param model: The trained model
        :param vec_normalize: The VecNormalize it was trained under (only its statistics are read)
        :param name: Name of the skill
        :param max_steps: Most low-level steps per invocation
        :param termination: Optional termination condition (see ``Skill``)
        :param kwargs: Other ``Skill`` keyword arguments
        :return: The skill
        """
        return cls(
            model, name, max_steps, termination, normalization=ObsNormalization.from_vec_normalize(vec_normalize), **kwargs
        )

    @classmethod
    def from_options(
        cls,
        model: BaseAlgorithm | BasePolicy,
        options: gym.Env,
        name: str,
        max_steps: int,
        termination: TerminationSpec | None = None,
        **kwargs: Any,
    ) -> Skill:
        """
        Turn a meta-controller trained over ``options`` into a skill for a higher level.

        :param model: The trained meta-controller (e.g. a DQN), acting on ``options.observation_space``
        :param options: The OptionsWrapper it was trained on (or a Gymnasium wrapper around one): its ``skills``,
            ``option_steps`` and ``include_last_skill`` are copied
        :param name: Name of the meta-skill
        :param max_steps: Most low-level steps one invocation of the meta-skill runs for
        :param termination: Optional termination condition (see ``Skill``)
        :param kwargs: Other ``Skill`` keyword arguments (e.g. ``normalization``)
        :return: The meta-skill
        """
        env: Any = options
        # Duck-typed (this module sits below wrapper.py): the OptionsWrapper is the env that has its three properties.
        while not all(hasattr(env, attr) for attr in ("skills", "option_steps", "include_last_skill")):
            if not isinstance(env, gym.Wrapper):
                raise TypeError(
                    f"from_options needs the OptionsWrapper the model was trained on, got {type(options).__name__}"
                )
            env = env.env
        return cls(
            model,
            name,
            max_steps,
            termination,
            children=env.skills,
            option_steps=env.option_steps,
            include_last_skill=env.include_last_skill,
            observation_extras=getattr(env, "observation_extras", ()),
            **kwargs,
        )

    @property
    def is_meta(self) -> bool:
        """Whether the skill picks among children."""
        return self.children is not None

    @property
    def active_child(self) -> Skill | None:
        """For a meta-skill, the child that acts at the next ``predict`` unless its step budget is spent (in the first
        env of a batch)."""
        if self.children is None or len(self._state.child) == 0 or self._state.child[0] == NONE:
            return None
        return self.children[int(self._state.child[0])]

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Forget which child is running (called by OptionsWrapper each time it starts this skill).

        :param rows: only in these envs of a batch (None: in every env)
        """
        self._state.reset(rows)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        The skill's action, like SB3's ``predict``.

        :param observation: Raw environment observation, or a batch of them (one per env of a VecEnv: a meta-skill
            keeps which child runs in each env)
        :param state: Unused (kept for the SB3 signature)
        :param episode_start: For a meta-skill, the envs whose episode starts: their state is reset (so
            ``evaluate_policy`` works, with one env or several)
        :param deterministic: Whether the model acts greedily (True for skills)
        :return: The action and ``state``
        """
        if self.children is None:
            obs = observation if self.normalization is None else self.normalization(observation)
            with th.no_grad():
                action, _ = self.policy.predict(obs, deterministic=deterministic)  # type: ignore[arg-type]
            return action, state
        obs = np.asarray(observation)
        batched = is_vectorized_observation(obs, self.observation_space)
        if not batched:
            obs = obs[None]
        if episode_start is not None and np.any(episode_start):
            starts = np.flatnonzero(np.asarray(episode_start, dtype=bool).reshape(-1))
            # The envs' reset infos were observed just before this first step: keep them (observation extras)
            self._state.reset(starts if batched else None, keep_info=True)
        action = self._act(obs, np.arange(len(obs)), deterministic)
        return (action if batched else action[0]), state

    def observe(self, observation: Any, info: Mapping[str, Any] | Sequence[Mapping[str, Any]], row: int | None = None) -> None:
        """
        What the env returned after a low-level step this skill acted in: every runner calls it, so a meta-skill
        ends the children whose termination condition fires (a new one is picked at the next ``predict``), at
        every level of the tree. A leaf has nothing to do.

        :param observation: the observation after the step, or a batch of them (one per env)
        :param info: the step's ``info``, or the list of a batch's infos
        :param row: with a single ``info``: the env of a batch it belongs to (default 0)
        :raises ValueError: a batch whose observations and infos differ in number
        """
        if self.children is None:
            return
        if isinstance(info, Mapping):
            self._observe(np.asarray(observation)[None], [info], np.array([0 if row is None else int(row)]))
            return
        infos = list(info)
        observations = np.asarray(observation)
        if len(observations) != len(infos):
            raise ValueError(f"Skill {self.name!r}: observe got {len(observations)} observations and {len(infos)} infos")
        self._observe(observations, infos, np.arange(len(infos)))

    def terminates(self, observation: Any, info: Mapping[str, Any], context: OptionContext) -> bool:
        """
        :param observation: the observation after a low-level step of this skill's option
        :param info: that step's info
        :param context: the option so far (kept by whoever runs it)
        :return: whether this skill's termination condition ends the option here
        """
        if self.termination is None:
            return False
        if isinstance(self.termination, Termination):
            return bool(self.termination(observation, info, context))
        return bool(self.termination(observation, dict(info)))

    def should_terminate(self, observation: Any, info: Mapping[str, Any], context: OptionContext | None = None) -> bool:
        """
        :meth:`observe` and :meth:`terminates` for a single env (what ``OptionsWrapper`` calls after each step).

        :param observation: Observation after the step
        :param info: Info of the step
        :param context: the option so far (None: an option whose first step this is)
        :return: Whether this skill's option ends here
        """
        self.observe(observation, info)
        return self.terminates(observation, info, context if context is not None else OptionContext(1, info))

    def iter_tree(self) -> list[Skill]:
        """:return: This skill and all its descendants, depth first"""
        out = [self]
        for child in self.children or ():
            out.extend(child.iter_tree())
        return out

    def __repr__(self) -> str:
        kids = f", children={[c.name for c in self.children]}" if self.children else ""
        return f"Skill({self.name!r}, {self.algorithm}, max_steps={self.max_steps}{kids})"


def observe_callback(skill: Skill) -> Callable[[dict[str, Any], dict[str, Any]], None]:
    """
    A ``callback`` for SB3's ``evaluate_policy`` that shows ``skill`` each env's step (:meth:`Skill.observe`), so a
    tree's termination conditions hold there too.

    :param skill: the skill being evaluated
    :return: the callback
    """

    def callback(local_vars: dict[str, Any], _globals: dict[str, Any]) -> None:
        row = int(local_vars["i"])
        skill.observe(local_vars["new_observations"][row], local_vars["infos"][row], row=row)

    return callback


def option_limit(skill: Skill, option_steps: int) -> int:
    """
    :param skill: A skill
    :param option_steps: The OptionsWrapper's cap on the low-level steps of one meta-step
    :return: The most low-level steps one invocation of ``skill`` may take
    """
    return min(skill.max_steps, option_steps)


def as_skill(obj: Skill | BaseAlgorithm | BasePolicy, index: int, max_steps: int) -> Skill:
    """
    :param obj: A Skill, or a plain SB3 model/policy to wrap with default settings
    :param index: Position in the skill list (used in the default name, e.g. ``DDPG_0``)
    :param max_steps: ``max_steps`` given to a wrapped model
    :return: A Skill
    """
    if isinstance(obj, Skill):
        return obj
    if isinstance(obj, BaseAlgorithm | BasePolicy):
        return Skill(obj, f"{type(obj).__name__}_{index}", max_steps)
    raise TypeError(f"Skill {index} must be a Skill or an SB3 model, got {type(obj).__name__}")
