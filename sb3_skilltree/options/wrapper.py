"""OptionsWrapper: frozen skills become the discrete actions of a meta-controller."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy

from sb3_skilltree.common.checks import check_int
from sb3_skilltree.options.observations import check_extras, info_extras, meta_observation_space, one_hot_rows
from sb3_skilltree.options.skill import Skill, as_skill, option_limit
from sb3_skilltree.options.terminations import OptionContext


class OptionsWrapper(gym.Wrapper):
    """
    Turn an environment with a ``Box`` action space into a semi-MDP whose actions are skills.

    Action ``i`` runs ``skills[i]`` from the current observation until its termination condition fires,
    ``min(skills[i].max_steps, option_steps)`` low-level steps pass, or the episode ends. The meta-step returns

    - the discounted sum of the low-level rewards ``sum_k gamma^k r_k``,
    - the episode's ``terminated``/``truncated`` flags of the last low-level step,
    - the last low-level step's ``info`` (so course metrics such as ``is_success`` pass through), plus
      ``option_steps`` (N), ``option_discount`` (gamma^N, what ``SMDPReplayBuffer`` bootstraps with),
      ``skill`` (its name), ``skill_index`` and ``option_reward_sum`` (the undiscounted sum of the low-level rewards:
      a ``Monitor`` around this wrapper sums the discounted meta-rewards, so use this for the plain episode return).

    Skills keep their internal state only within one ``step`` (each start calls ``skill.reset()``), so several
    OptionsWrappers (e.g. the envs of a ``DummyVecEnv``) may share the same Skill objects.

    Train the meta-controller with ``DQN(..., replay_buffer_class=SMDPReplayBuffer)`` so that its targets
    discount by gamma^N (h-DQN, eq. 5); use the same ``gamma`` here and in the DQN.

    :param env: The environment (any Gymnasium env with a Box action space)
    :param skills: The skills, in action order; plain SB3 models are wrapped as ``Skill(model, f"{Class}_{i}",
        option_steps)``
    :param option_steps: Cap on the low-level steps of one meta-step (each skill's ``max_steps`` also applies)
    :param gamma: Discount factor of the low-level rewards
    :param include_last_skill: Append a one-hot of the skill that ran last (zeros after reset) to the observation;
        needs a 1-D Box observation space
    :param observation_extras: Info keys whose values (numbers, clipped to ``+-EXTRA_CLIP``) are appended to the
        observation, before the one-hot: what the meta-controller needs to choose beyond what the skills observe
        (e.g. ``next_obstacle_distance``, ``next_obstacle_height``), read from the last low-level step's info (the
        reset's after a reset); needs a 1-D Box observation space
    """

    def __init__(
        self,
        env: gym.Env,
        skills: Sequence[Skill | BaseAlgorithm | BasePolicy],
        option_steps: int = 10,
        gamma: float = 0.99,
        include_last_skill: bool = False,
        observation_extras: Sequence[str] = (),
    ):
        super().__init__(env)
        self._option_steps = check_int("option_steps", option_steps)
        if isinstance(gamma, bool) or not isinstance(gamma, float | int) or not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
        self._gamma = float(gamma)
        if isinstance(skills, Skill | BaseAlgorithm | BasePolicy) or not isinstance(skills, Sequence):
            raise TypeError(f"skills must be a list of Skills or SB3 models, got {type(skills).__name__}")
        if len(skills) == 0:
            raise ValueError("OptionsWrapper needs at least one skill, got an empty list")
        self._skills = tuple(as_skill(skill, i, self._option_steps) for i, skill in enumerate(skills))
        if not isinstance(env.action_space, spaces.Box):
            hint = (
                " (a Discrete-action env is already a discrete choice)"
                if isinstance(env.action_space, spaces.Discrete)
                else ""
            )
            raise TypeError(
                f"OptionsWrapper needs an env with a continuous Box action space, got {env.action_space}{hint}; "
                f"skill {self._skills[0].name!r} acts in {self._skills[0].action_space}"
            )
        self._check_skills()
        self._limits = tuple(option_limit(skill, self._option_steps) for skill in self._skills)

        n_skills = len(self._skills)
        self._include_last_skill = bool(include_last_skill)
        self._extras = check_extras(observation_extras)
        self.action_space = spaces.Discrete(n_skills)
        self.observation_space = meta_observation_space(
            env.observation_space, n_skills, self._include_last_skill, self._extras
        )
        self._one_hots = one_hot_rows(n_skills, self.observation_space.dtype)
        self._last_obs: Any = None
        self._last_info: dict[str, Any] = {}
        self._last_skill = n_skills  # row of zeros in _one_hots

    def _check_skills(self) -> None:
        names = [skill.name for skill in self._skills]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"Skill names must be unique (they identify the skill in info['skill']), repeated: {duplicates}")
        env_obs, env_act = self.env.observation_space, self.env.action_space
        for skill in self._skills:
            if skill.observation_space != env_obs:
                raise ValueError(
                    f"Skill {skill.name!r} observes {skill.observation_space}, but the env's observation space is {env_obs}"
                )
            if skill.action_space != env_act:
                raise ValueError(f"Skill {skill.name!r} acts in {skill.action_space}, but the env's action space is {env_act}")

    @property
    def skills(self) -> tuple[Skill, ...]:
        """The skills, in action order."""
        return self._skills

    @property
    def skill_names(self) -> list[str]:
        """Names of the skills, in action order."""
        return [skill.name for skill in self._skills]

    @property
    def option_steps(self) -> int:
        """Cap on the low-level steps of one meta-step."""
        return self._option_steps

    @property
    def gamma(self) -> float:
        """Discount factor of the low-level rewards."""
        return self._gamma

    @property
    def include_last_skill(self) -> bool:
        """Whether the observation ends with a one-hot of the skill that ran last."""
        return self._include_last_skill

    @property
    def observation_extras(self) -> tuple[str, ...]:
        """The info keys appended to the observation."""
        return self._extras

    def _observation(self, obs: Any, info: dict[str, Any]) -> Any:
        if not (self._include_last_skill or self._extras):
            return obs
        dtype = self._one_hots.dtype
        parts = [obs, info_extras(info, self._extras, dtype)]
        if self._include_last_skill:
            parts.append(self._one_hots[self._last_skill])
        return np.concatenate(parts).astype(dtype, copy=False)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """
        :param seed: Seed passed to the wrapped env
        :param options: Options passed to the wrapped env
        :return: The first observation and the env's reset info
        """
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs, self._last_info = obs, info
        self._last_skill = len(self._skills)
        return self._observation(obs, info), info

    def _skill_index(self, action: Any) -> int:
        if isinstance(action, int | np.integer):
            index = int(action)
        else:
            array = np.asarray(action)
            if array.size != 1 or not np.issubdtype(array.dtype, np.integer):
                raise ValueError(f"OptionsWrapper action must be one integer skill index, got {action!r}")
            index = int(array.reshape(()))
        if not 0 <= index < len(self._skills):
            raise ValueError(f"Skill index {index} out of range: this OptionsWrapper has {len(self._skills)} skills")
        return index

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """
        Run one option.

        :param action: Index of the skill to run
        :return: observation, discounted reward sum, terminated, truncated, info (see the class docstring)
        """
        if self._last_obs is None:
            raise RuntimeError("Call reset() before step()")
        index = self._skill_index(action)
        skill = self._skills[index]
        skill.reset()
        skill.observe(self._last_obs, self._last_info)  # a meta-skill starts from the state it is given
        # Local names: this loop runs once per low-level step.
        predict, observe, terminates, env_step = skill.predict, skill.observe, skill.terminates, self.env.step
        limit, gamma = self._limits[index], self._gamma
        obs = self._last_obs
        total, raw_total, discount, n_steps = 0.0, 0.0, 1.0, 0
        first_info = None
        while True:
            low_action, _ = predict(obs)
            obs, reward, terminated, truncated, info = env_step(low_action)
            reward = float(reward)
            total += discount * reward
            raw_total += reward
            discount *= gamma
            n_steps += 1
            if terminated or truncated or n_steps >= limit:
                break
            observe(obs, info)  # a meta-skill ends its own children's options
            first_info = info if first_info is None else first_info
            if skill.termination is not None and terminates(obs, info, OptionContext(n_steps, first_info)):
                break
        self._last_obs, self._last_info = obs, info
        self._last_skill = index
        info = dict(info)  # one copy per meta-step: never mutate the env's own dict
        info["option_steps"] = n_steps
        info["option_discount"] = discount
        info["skill"] = skill.name
        info["skill_index"] = index
        info["option_reward_sum"] = raw_total
        return self._observation(obs, info), total, bool(terminated), bool(truncated), info
