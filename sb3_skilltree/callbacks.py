"""What a course run shows in SB3's logger (and so in TensorBoard): course metrics, skill choices, evaluations.

:class:`CourseMetricsCallback` records, for every training episode that ends, the course metrics of its last
``info`` (``course/obstacles_cleared``, ``course/is_success``, ``course/flipped``, ``course/x_position``) and, for
a meta-controller, the share of meta-steps that chose each skill (``skills/<name>``), all as means over the
episodes and meta-steps since the last dump. SB3 dumps them with its own figures (every ``log_interval``
episodes for off-policy algorithms). :func:`record_evaluation` writes an evaluation's figures under ``eval/``.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
from pathlib import Path

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

#: The ``info`` keys of a course's last step that are logged (as means over the episodes since the last dump).
COURSE_METRICS = ("obstacles_cleared", "is_success", "flipped", "x_position")


class CourseMetricsCallback(BaseCallback):
    """Log course metrics of finished episodes and a meta-controller's skill choices through ``self.logger``.

    Works on any env: keys missing from ``info`` are skipped, and skill choices are read from
    ``info["skill"]`` (what :class:`~sb3_skilltree.options.OptionsWrapper` sets on every meta-step).
    """

    def __init__(self) -> None:
        super().__init__()
        self._skills: list[str] = []

    def _on_training_start(self) -> None:
        try:
            names = self.training_env.get_attr("skill_names")[0]
        except AttributeError:  # not an OptionsWrapper: a leaf
            names = []
        self._skills = [str(name) for name in names]

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if "skill" in info:
                if info["skill"] not in self._skills:  # the names could not be read at the start
                    self._skills.append(str(info["skill"]))
                for name in self._skills:
                    self.logger.record_mean(f"skills/{name}", float(info["skill"] == name))
            if done:
                for key in COURSE_METRICS:
                    if key in info:
                        self.logger.record_mean(f"course/{key}", float(info[key]))
        return True


def check_tensorboard_log(folder: str | Path | None) -> Path | None:
    """A ``--tensorboard-log`` folder, checked before any training (SB3 would fail only once ``learn`` starts).

    :param folder: the folder (None: no TensorBoard)
    :raises ValueError: it exists and is not a folder
    :raises ImportError: the ``tensorboard`` package is missing
    """
    if folder is None:
        return None
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise ValueError(f"tensorboard_log {str(path)!r} is a file, not a folder")
    if importlib.util.find_spec("tensorboard") is None:
        raise ImportError(f"tensorboard_log {str(path)!r} needs the tensorboard package: pip install tensorboard")
    return path


#: Keys of an evaluation's figures that describe it rather than measure it: not logged.
EVALUATION_SETTINGS = ("episodes", "seed")


def record_evaluation(model: BaseAlgorithm, figures: Mapping[str, float]) -> bool:
    """Write an evaluation's figures under ``eval/`` at the model's ``num_timesteps`` and dump them.

    :param model: the model evaluated; its logger is the one ``learn`` set up (a model loaded from a finished
        checkpoint has none: nothing is written)
    :param figures: name -> value (e.g. ``success_rate``, ``mean_obstacles_cleared``); :data:`EVALUATION_SETTINGS`
        are skipped
    :return: whether anything was written
    """
    try:
        logger = model.logger
    except AttributeError:
        return False
    for name, value in figures.items():
        if name not in EVALUATION_SETTINGS:
            logger.record(f"eval/{name}", float(value))
    logger.dump(model.num_timesteps)
    return True
