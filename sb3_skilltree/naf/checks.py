"""The checks of NAF's constructor arguments: a bounded ``Box`` action space, and hyperparameters of the right types and
ranges (with :mod:`sb3_skilltree.common.checks`, naming the argument on failure)."""

from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_skilltree.common.checks import check_choice, check_int, check_number

EXPLORATION_NOISES = (None, "P")
LOSS_TYPES = ("mse", "huber")
#: The integer arguments and their smallest values (``gradient_steps=-1``: as many as env steps collected)
INT_ARGUMENTS = {"buffer_size": 1, "batch_size": 1, "learning_starts": 0, "gradient_steps": -1, "n_steps": 1}


def check_action_space(action_space: spaces.Space) -> None:
    """
    :param action_space: The environment's action space
    :raises TypeError: if it is not a ``Box``
    :raises ValueError: if it is a ``Box`` with an infinite bound
    """
    if not isinstance(action_space, spaces.Box):
        raise TypeError(
            f"NAF only supports continuous Box action spaces (action_space must be a gymnasium.spaces.Box), got {action_space}"
        )
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise ValueError(
            f"NAF needs a bounded Box action space (finite `low` and `high`, as the greedy action is tanh-squashed), "
            f"got {action_space}"
        )


def check_hyperparameters(**kwargs: Any) -> dict[str, Any]:
    """
    Validate the constructor arguments with ``sb3_skilltree.common.checks``, naming the argument on failure.

    :param kwargs: The arguments to check, by name
    :return: The integer arguments as Python ``int`` (an integral float such as ``!!float 1e6`` from a zoo file
        is accepted)
    :raises ValueError: on a value out of range
    :raises TypeError: on a value of the wrong type
    """
    ints = {}
    for name, low in INT_ARGUMENTS.items():
        value = kwargs[name]
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        ints[name] = check_int(name, value, low)
    check_number("tau", kwargs["tau"], 0.0, 1.0, low_open=True, high_open=False)
    check_number("gamma", kwargs["gamma"], 0.0, 1.0, high_open=False)
    check_choice("exploration_noise", kwargs["exploration_noise"], EXPLORATION_NOISES)
    check_number("exploration_noise_scale", kwargs["exploration_noise_scale"], 0.0)
    check_choice("loss_type", kwargs["loss_type"], LOSS_TYPES)
    if kwargs["max_grad_norm"] is not None:
        check_number("max_grad_norm (None or a number)", kwargs["max_grad_norm"], 0.0, low_open=True)
    if not callable(kwargs["learning_rate"]):
        check_number("learning_rate (a number or a schedule)", kwargs["learning_rate"], 0.0, low_open=True)
    return ints
