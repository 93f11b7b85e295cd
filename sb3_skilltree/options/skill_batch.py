"""A skill on a batch of envs: the part of :class:`~sb3_skilltree.options.skill.Skill` that acts and observes by row
of its :class:`~sb3_skilltree.options.meta_state.MetaState`, one row per env (a single env is the batch of one)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import torch as th
from stable_baselines3.common.policies import BasePolicy

from sb3_skilltree.options.meta_state import NONE, MetaState
from sb3_skilltree.options.normalization import ObsNormalization
from sb3_skilltree.options.observations import info_extras
from sb3_skilltree.options.terminations import OptionContext


class SkillBatch:
    """Acting and observing on a batch of envs: a leaf predicts for every row at once; a meta-skill picks a child in
    the rows where one is due, hands each child the rows it runs in, and ends a child's option in the rows where its
    termination condition fires, at every level of the tree.

    A mixin of :class:`~sb3_skilltree.options.skill.Skill`, which sets the attributes and defines the methods declared
    below for the type checker (its children are skills too).
    """

    if TYPE_CHECKING:
        children: tuple[SkillBatch, ...] | None
        policy: BasePolicy
        name: str
        normalization: ObsNormalization | None
        include_last_skill: bool
        observation_extras: tuple[str, ...]
        _state: MetaState
        _child_limits: np.ndarray
        _one_hots: np.ndarray

        def reset(self, rows: np.ndarray | None = None) -> None: ...

        def terminates(self, observation: Any, info: Mapping[str, Any], context: OptionContext) -> bool: ...

    def _act(self, obs: np.ndarray, rows: np.ndarray, deterministic: bool) -> np.ndarray:
        """Actions for a batch ``obs`` whose entries are envs ``rows`` of this skill's state."""
        if self.children is None:
            obs = obs if self.normalization is None else self.normalization(obs)
            with th.no_grad():
                action, _ = self.policy.predict(obs, deterministic=deterministic)  # type: ignore[arg-type]
            return np.asarray(action)
        self._state.ensure(int(rows.max()) + 1)
        due = self._due(obs, rows)
        if len(due):
            self._pick_children(obs[np.searchsorted(rows, due)], due, deterministic)
        actions: np.ndarray | None = None
        child = self._state.child[rows]
        for index in np.unique(child):
            where = np.flatnonzero(child == index)
            part = self.children[index]._act(obs[where], rows[where], deterministic)
            if actions is None:
                actions = np.empty((len(rows), *part.shape[1:]), dtype=part.dtype)
            actions[where] = part
        self._state.steps[rows] += 1
        assert actions is not None
        return actions

    def _due(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The envs among ``rows`` (observations ``obs``) that pick a child now: none runs, or its option ended."""
        return self._state.due(rows, self._child_limits)

    def _meta_observation(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """What the model sees in envs ``rows``: the observation, the extras and the last skill's one-hot, normalised."""
        assert self.children is not None
        meta_obs = obs
        if self.include_last_skill or self.observation_extras:
            parts = [obs]
            if self.observation_extras:
                parts.append(np.stack([self._extras_of(int(row)) for row in rows]))
            if self.include_last_skill:
                last = self._state.last_child[rows]
                parts.append(self._one_hots[np.where(last == NONE, len(self.children), last)])
            meta_obs = np.concatenate(parts, axis=1).astype(self._one_hots.dtype, copy=False)
        return meta_obs if self.normalization is None else self.normalization(meta_obs)

    def _choices(self, obs: np.ndarray, rows: np.ndarray, deterministic: bool) -> np.ndarray:
        """The child the model picks in each of envs ``rows`` (observations ``obs``), without starting it."""
        with th.no_grad():
            choices, _ = self.policy.predict(self._meta_observation(obs, rows), deterministic=deterministic)
        return np.asarray(choices, dtype=np.int64).reshape(-1)

    def _pick_children(self, obs: np.ndarray, rows: np.ndarray, deterministic: bool) -> None:
        """Pick a child with the model in each of ``rows`` (observations ``obs``) and start it there."""
        assert self.children is not None
        choices = self._choices(obs, rows, deterministic)
        self._state.start(rows, choices)
        for index in np.unique(choices):
            kid, kid_rows = self.children[index], rows[choices == index]
            kid.reset(kid_rows)
            if kid.children is not None:  # a meta child starts from what this skill last saw
                for row in kid_rows.tolist():
                    kid._state.last_info[row] = self._state.last_info[row]

    def _observe(self, obs: np.ndarray, infos: list[Mapping[str, Any]], rows: np.ndarray) -> None:
        """:meth:`observe` for envs ``rows`` (batch entries ``obs``, ``infos``)."""
        if self.children is None:
            return
        self._state.ensure(int(rows.max()) + 1)
        for i, row in enumerate(rows.tolist()):
            self._state.last_info[row] = infos[i]
        child = self._state.child[rows]
        for index in np.unique(child[child != NONE]).tolist():
            where = np.flatnonzero(child == index)
            kid = self.children[index]
            kid._observe(obs[where], [infos[i] for i in where], rows[where])
            for i in where.tolist():
                row = int(rows[i])
                first = self._state.first_info[row]
                if first is None:
                    first = self._state.first_info[row] = infos[i]
                if kid.terminates(obs[i], infos[i], OptionContext(int(self._state.steps[row]), first)):
                    self._state.child[row] = NONE

    def _extras_of(self, row: int) -> np.ndarray:
        """The observation extras of env ``row``, from the last info it was shown."""
        info = self._state.last_info[row]
        if info is None:
            raise ValueError(
                f"Meta-skill {self.name!r} observes info extras {list(self.observation_extras)}: call "
                f"observe(obs, info) after the env's reset and after each step before it picks a skill (env {row})"
            )
        return info_extras(info, self.observation_extras, self._one_hots.dtype)
