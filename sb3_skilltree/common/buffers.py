"""Replay buffers: NAF's default one, which samples SB3's minibatches with fewer copies, and copying one buffer's
transitions into another."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from sb3_skilltree.common.checks import check_int


class GatherReplayBuffer(ReplayBuffer):
    """
    SB3's ``ReplayBuffer`` with a faster ``sample``: the same random draws and the same samples, bit for bit.

    SB3 picks the sampled rows with two-dimensional fancy indexing (``array[batch_inds, env_indices]``) and copies
    each picked array once more into a tensor (``th.tensor``). Here the ``(buffer_size, n_envs, ...)`` arrays are
    viewed as ``(buffer_size * n_envs, ...)`` and the rows taken with one ``np.take`` per field, whose fresh result a
    CPU tensor then shares (``th.from_numpy``, no copy; other devices get one transfer). The index draws
    (``np.random.randint`` for the rows, then for the envs) are SB3's, in SB3's order, so a seeded run samples exactly
    the minibatches it would with ``ReplayBuffer``; dtypes, shapes, the timeout handling and ``VecNormalize``
    normalisation are SB3's too. Storage, ``add``, saving and loading are inherited unchanged, so a pickled
    ``ReplayBuffer`` and this one hold the same data.

    Same constructor as ``ReplayBuffer`` (``buffer_size``, ``observation_space``, ``action_space``, ``device``,
    ``n_envs``, ``optimize_memory_usage``, ``handle_timeout_termination``).
    """

    def _take(self, array: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """
        :param array: One of the buffer's ``(buffer_size, n_envs, ...)`` arrays
        :param rows: Flat row indices ``batch_ind * n_envs + env_ind``
        :return: The picked entries, a new array of shape ``(len(rows), ...)``
        """
        return array.reshape(self.buffer_size * self.n_envs, *array.shape[2:]).take(rows, axis=0)

    def _to_tensor(self, array: np.ndarray) -> th.Tensor:
        # ``array`` is a fresh result of ``np.take``: on the CPU the tensor can share it
        if self.device.type == "cpu":
            return th.from_numpy(array)
        return th.as_tensor(array, device=self.device)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        # Sample randomly the env idx (SB3's draw, after the rows' draw in ``sample``)
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        return self._gather(batch_inds, env_indices, env)

    def _batch_indices(self, batch_size: int) -> np.ndarray:
        """
        The rows of one minibatch, drawn as SB3's ``ReplayBuffer.sample`` draws them (never the row at ``pos`` with
        ``optimize_memory_usage``: its next observation is not stored yet).

        :param batch_size: Number of transitions
        """
        if not self.optimize_memory_usage:
            return np.random.randint(0, self.buffer_size if self.full else self.pos, size=batch_size)
        if self.full:
            return (np.random.randint(1, self.buffer_size, size=batch_size) + self.pos) % self.buffer_size
        return np.random.randint(0, self.pos, size=batch_size)

    def sample_batches(
        self, count: int, batch_size: int, env: VecNormalize | None = None, chunk: int = 32
    ) -> Iterator[ReplayBufferSamples]:
        """
        ``count`` minibatches, the ones ``count`` calls of ``sample(batch_size, env)`` would return, in the same
        order and with the same draws: the draws of up to ``chunk`` minibatches are made first, then their rows
        gathered with one ``np.take`` per field and handed out as views (a few ops per minibatch instead of ~15).
        Nothing may draw from NumPy's global generator, or add to the buffer, between two minibatches.

        :param count: Number of minibatches
        :param batch_size: Transitions per minibatch
        :param env: ``VecNormalize`` to normalise with, as in ``sample``
        :param chunk: Most minibatches gathered together (bounds the memory: ``chunk * batch_size`` transitions)
        :raises TypeError: a count, size or chunk that is not an integer
        :raises ValueError: ``count`` < 0, ``batch_size`` or ``chunk`` < 1
        """
        count, batch_size, chunk = check_int("count", count, 0), check_int("batch_size", batch_size), check_int("chunk", chunk)
        return self._batches(count, batch_size, env, chunk)

    def _batches(self, count: int, batch_size: int, env: VecNormalize | None, chunk: int) -> Iterator[ReplayBufferSamples]:
        for start in range(0, count, chunk):
            size = min(chunk, count - start)
            draws = []
            for _ in range(size):  # SB3's order: a minibatch's rows, then its envs
                batch_inds = self._batch_indices(batch_size)
                draws.append((batch_inds, np.random.randint(0, high=self.n_envs, size=(batch_size,))))
            batch_inds, env_indices = (np.concatenate(column) for column in zip(*draws, strict=True))
            gathered = self._gather(batch_inds, env_indices, env)
            fields = (gathered.observations, gathered.actions, gathered.next_observations, gathered.dones, gathered.rewards)
            for i in range(size):
                part = slice(i * batch_size, (i + 1) * batch_size)
                yield ReplayBufferSamples(*(field[part] for field in fields))

    def _gather(self, batch_inds: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None) -> ReplayBufferSamples:
        """
        :param batch_inds: The transitions' rows
        :param env_indices: Their envs
        :param env: ``VecNormalize`` to normalise with
        :return: The transitions, as ``ReplayBuffer._get_samples`` returns them
        """
        rows = batch_inds * self.n_envs + env_indices

        if self.optimize_memory_usage:
            # obs and next_obs share one array: the next observation is the next row's
            next_obs = self._take(self.observations, ((batch_inds + 1) % self.buffer_size) * self.n_envs + env_indices)
        else:
            next_obs = self._take(self.next_observations, rows)

        data = (
            self._normalize_obs(self._take(self.observations, rows), env),
            self._take(self.actions, rows),
            self._normalize_obs(next_obs, env),
            # Only use dones that are not due to timeouts (timeouts are all False without timeout handling)
            (self._take(self.dones, rows) * (1 - self._take(self.timeouts, rows))).reshape(-1, 1),
            self._normalize_reward(self._take(self.rewards, rows).reshape(-1, 1), env),
        )
        return ReplayBufferSamples(*(self._to_tensor(np.ascontiguousarray(array)) for array in data))


def append_transitions(target: ReplayBuffer, source: ReplayBuffer) -> None:
    """
    Add every transition of ``source``, oldest first, to ``target`` after the ones it holds: a fine-tuned model's
    buffer can start with the transitions of the run it starts from, and keep them while its own are added.

    :param target: A buffer with room for all of ``source``'s transitions after its own (a fresh one, usually); where
        the two sets meet, an episode that had not ended is marked as cut by a time limit (``dones`` and ``timeouts``,
        with ``handle_timeout_termination``)
    :param source: A buffer of the same spaces, number of envs and layout (e.g. one loaded with ``load_from_pkl``)
    :raises TypeError: ``source`` or ``target`` is not an SB3 ``ReplayBuffer``
    :raises ValueError: their spaces, number of envs or memory layout differ, or ``target`` has no room for them
    """
    for name, buffer in (("target", target), ("source", source)):
        if not isinstance(buffer, ReplayBuffer) or isinstance(buffer, DictReplayBuffer):
            raise TypeError(
                f"append_transitions: {name} must be an SB3 ReplayBuffer (not a DictReplayBuffer), got {type(buffer).__name__}"
            )
    for attribute in ("observation_space", "action_space", "n_envs", "optimize_memory_usage"):
        theirs, ours = getattr(source, attribute), getattr(target, attribute)
        if theirs != ours:
            raise ValueError(f"append_transitions: the source buffer's {attribute} {theirs} differs from the target's {ours}")
    if source.optimize_memory_usage:
        raise ValueError(
            "append_transitions: buffers with optimize_memory_usage=True (obs and next_obs in one array) are not supported"
        )
    count, start = source.size(), target.pos
    if target.full or target.buffer_size - start < count:
        free = 0 if target.full else target.buffer_size - start
        raise ValueError(f"append_transitions: the target buffer has room for {free} transitions, the source holds {count}")
    # A full source wrapped around: its oldest transition is at ``pos``
    order = np.roll(np.arange(source.buffer_size), -source.pos)[:count] if source.full else np.arange(count)
    for field in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        getattr(target, field)[start : start + count] = getattr(source, field)[order]
    # Where one run's transitions meet the next's, an episode that did not end is cut: marked as a time limit, so a
    # 1-step target bootstraps as before and an n-step return does not run on into the other run's transitions
    if target.handle_timeout_termination:
        for seam in {start - 1, start + count - 1} - {-1}:
            cut = target.dones[seam] == 0
            target.dones[seam, cut], target.timeouts[seam, cut] = 1.0, 1.0
    target.pos = start + count
    target.full = target.pos == target.buffer_size
    if target.full:
        target.pos = 0
