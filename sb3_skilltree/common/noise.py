"""Action noise whose scale follows a schedule (SB3's noises keep theirs fixed)."""

from __future__ import annotations

import numpy as np
from numpy.typing import DTypeLike
from stable_baselines3.common.noise import NormalActionNoise

from sb3_skilltree.common.checks import check_int


class DecayingNormalActionNoise(NormalActionNoise):
    """Gaussian action noise whose standard deviation falls linearly from ``sigma`` to ``final_sigma`` over
    ``decay_steps`` draws, then stays at ``final_sigma``.

    One draw is one environment step: SB3 adds the noise to the random actions before ``learning_starts`` too, and with
    ``n_envs > 1`` its ``VectorizedActionNoise`` gives each env a copy that counts its own steps. ``reset()`` (the end
    of an episode) does not rewind the schedule. The draw count is part of the object, so a model saved and loaded
    with its noise (or a run resumed by :mod:`sb3_skilltree.common.run_state`) goes on where it stopped.

    :param mean: mean of the noise, one entry per action
    :param sigma: standard deviation at the first draw, one entry per action
    :param final_sigma: standard deviation from draw ``decay_steps`` on, the shape of ``sigma``
    :param decay_steps: number of draws over which the standard deviation moves from ``sigma`` to ``final_sigma``
    :param dtype: type of the noise returned
    :raises ValueError: shapes that differ, a negative or non-finite standard deviation, ``decay_steps`` < 1
    :raises TypeError: ``decay_steps`` not an integer
    """

    def __init__(
        self,
        mean: np.ndarray,
        sigma: np.ndarray,
        final_sigma: np.ndarray,
        decay_steps: int,
        dtype: DTypeLike = np.float32,
    ) -> None:
        mean, sigma, final_sigma = (np.asarray(value, dtype=np.float64) for value in (mean, sigma, final_sigma))
        if not mean.shape == sigma.shape == final_sigma.shape:
            raise ValueError(
                f"mean, sigma and final_sigma must have one shape, got {mean.shape}, {sigma.shape} and {final_sigma.shape}"
            )
        for name, value in (("mean", mean), ("sigma", sigma), ("final_sigma", final_sigma)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be finite, got {value}")
        for name, value in (("sigma", sigma), ("final_sigma", final_sigma)):
            if np.any(value < 0):
                raise ValueError(f"{name} must be >= 0, got {value}")
        self.initial_sigma = sigma
        self.final_sigma = final_sigma
        self.decay_steps = check_int("decay_steps", decay_steps, 1)
        self.draws = 0
        super().__init__(mean, sigma.copy(), dtype)

    @property
    def sigma(self) -> np.ndarray:
        """The standard deviation of the next draw."""
        fraction = min(self.draws / self.decay_steps, 1.0)
        return self.initial_sigma + fraction * (self.final_sigma - self.initial_sigma)

    def __call__(self) -> np.ndarray:
        self._sigma = self.sigma
        self.draws += 1
        return super().__call__()

    def __repr__(self) -> str:
        return (
            f"DecayingNormalActionNoise(mu={self._mu}, sigma={self.initial_sigma}, final_sigma={self.final_sigma}, "
            f"decay_steps={self.decay_steps}, draws={self.draws})"
        )
