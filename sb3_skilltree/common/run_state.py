"""What a checkpoint carries besides ``model.zip`` and the replay buffer, so that a resumed run repeats the
uninterrupted one exactly (same machine, same thread count).

:func:`capture_run_state` takes, at the moment of a checkpoint:

- the random streams: Python's ``random``, NumPy's global generator (SB3's replay sampling and action noise),
  torch's CPU generator, and the model's action space (random actions before ``learning_starts``);
- the action noise object (SB3's ``learn`` resets it on every call; a resume puts it back);
- the model's last observation and episode-start flags (the episode goes on: no reset on resume);
- the env stack's state mid-episode: for every layer of every env of a ``DummyVecEnv`` (each wrapper, the base
  env) and for the VecEnv layers, the layer's attributes except its link to the layer below and open files. For a
  MuJoCo env that includes its ``MjModel`` and ``MjData`` (the full simulator state, the solver's warm start and
  a course's per-episode layout), its ``np_random``, and the counters of ``TimeLimit``, ``Monitor`` and the
  option wrappers.

:func:`restore_env_state` writes those attributes back, in place, into the layers of a freshly built env stack of
the same shape (so objects that others hold, such as a step counter, stay the same objects), and
:func:`restore_random_state` puts back the random streams and the noise once ``learn`` has set up.

An env stack that cannot be captured this way (a ``SubprocVecEnv``, a layer holding something that does not
pickle) gives ``None``: the caller then resumes as before, from a fresh episode with reseeded streams.
"""

from __future__ import annotations

import io
import pickle
import random
import warnings
from typing import Any

import cloudpickle
import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

#: Attributes never captured: links between layers (the fresh stack keeps its own) and the Monitor's file writer.
SKIPPED_ATTRIBUTES = frozenset({"env", "venv", "envs", "results_writer"})


def env_layers(env: gym.Env) -> list[gym.Env]:
    """Every layer of a Gymnasium env stack, outermost first, down to the base env.

    :param env: an env, wrapped or not
    """
    layers = [env]
    while isinstance(layers[-1], gym.Wrapper):
        layers.append(layers[-1].env)
    return layers


def vec_env_layers(venv: VecEnv) -> list[VecEnv]:
    """Every layer of a VecEnv stack, outermost first, down to the base VecEnv.

    :param venv: a VecEnv, wrapped or not
    """
    layers = [venv]
    while isinstance(layers[-1], VecEnvWrapper):
        layers.append(layers[-1].venv)
    return layers


def _layer_state(layer: Any) -> dict[str, Any]:
    return {
        key: value for key, value in vars(layer).items() if key not in SKIPPED_ATTRIBUTES and not isinstance(value, io.IOBase)
    }


def _shape(stacks: list[list[Any]]) -> list[list[str]]:
    return [[type(layer).__qualname__ for layer in stack] for stack in stacks]


def _stacks(venv: VecEnv) -> list[list[Any]] | None:
    """The VecEnv layers, then each env's layers; None unless the base VecEnv is a ``DummyVecEnv``."""
    layers = vec_env_layers(venv)
    base = layers[-1]
    if not isinstance(base, DummyVecEnv):
        return None
    return [layers] + [env_layers(env) for env in base.envs]


class _LayerPickler(cloudpickle.Pickler):
    """Pickles a reference from one layer to another (``self.course = env.unwrapped``) as its position."""

    def __init__(self, file: io.BytesIO, stacks: list[list[Any]]) -> None:
        super().__init__(file)
        self._positions = {id(layer): (i, j) for i, stack in enumerate(stacks) for j, layer in enumerate(stack)}

    def persistent_id(self, obj: Any) -> tuple[int, int] | None:
        return self._positions.get(id(obj))


class _LayerUnpickler(pickle.Unpickler):
    """Resolves those positions to the layers of the fresh stack."""

    def __init__(self, file: io.BytesIO, stacks: list[list[Any]]) -> None:
        super().__init__(file)
        self._stacks = stacks

    def persistent_load(self, pid: Any) -> Any:
        i, j = pid
        return self._stacks[i][j]


def capture_run_state(model: BaseAlgorithm) -> bytes:
    """The model's random streams, action noise, last observation and env stack, pickled.

    :param model: the model being trained
    :return: bytes for :func:`load_run_state`; the env part is ``None`` when the stack cannot be captured
    """
    env = model.get_env()
    stacks = None if env is None else _stacks(env)
    state: dict[str, Any] = {
        "random": {
            "python": random.getstate(),
            "numpy": np.random.get_state(),
            "torch": th.get_rng_state(),
            "action_space": model.action_space.np_random.bit_generator.state,
        },
        "action_noise": getattr(model, "action_noise", None),
        "last": {name: getattr(model, name, None) for name in ("_last_obs", "_last_original_obs", "_last_episode_starts")},
        "env": None,
    }
    if stacks is not None:
        buffer = io.BytesIO()
        try:
            _LayerPickler(buffer, stacks).dump([[_layer_state(layer) for layer in stack] for stack in stacks])
            state["env"] = {"shape": _shape(stacks), "layers": buffer.getvalue()}
        except Exception:  # any layer that does not pickle: resume from a fresh episode instead
            state["env"] = None
    return cloudpickle.dumps(state)


def load_run_state(data: bytes) -> dict[str, Any]:
    """The state :func:`capture_run_state` pickled.

    :param data: its bytes
    :raises ValueError: the bytes are not such a state
    """
    try:
        state = cloudpickle.loads(data)
    except Exception as error:
        raise ValueError(f"not a run state ({type(error).__name__}: {error})") from None
    if not isinstance(state, dict) or any(key not in state for key in ("random", "action_noise", "last", "env")):
        raise ValueError("not a run state (expected keys random, action_noise, last, env)")
    return state


def restore_env_state(model: BaseAlgorithm, state: dict[str, Any]) -> bool:
    """Put the captured env stack state and last observation back into ``model``'s (freshly built) env stack.

    :param model: the loaded model, on an env stack built like the captured one
    :param state: from :func:`load_run_state`
    :return: False (and nothing changed) when the state holds no env part or the model's stack cannot take it (a
        stack of other layers or another env count also warns)
    """
    env = model.get_env()
    fresh = None if env is None else _stacks(env)
    if state["env"] is None or fresh is None:
        return False
    if _shape(fresh) != state["env"]["shape"]:
        warnings.warn(
            f"the checkpoint's env stack is {state['env']['shape']}, the model's is {_shape(fresh)}: the resumed run "
            "starts a fresh episode with reseeded random streams instead of repeating the uninterrupted run",
            stacklevel=2,
        )
        return False
    saved = _LayerUnpickler(io.BytesIO(state["env"]["layers"]), fresh).load()
    for layers, states in zip(fresh, saved, strict=True):
        for layer, attributes in zip(layers, states, strict=True):
            vars(layer).update(attributes)
    for name, value in state["last"].items():
        setattr(model, name, value)
    return True


def restore_random_state(model: BaseAlgorithm, state: dict[str, Any]) -> None:
    """Put back the random streams and the action noise (call it last, when ``learn`` has set up).

    :param model: the model about to collect its next step
    :param state: from :func:`load_run_state`
    """
    streams = state["random"]
    random.setstate(streams["python"])
    np.random.set_state(streams["numpy"])
    th.set_rng_state(streams["torch"])
    model.action_space.np_random.bit_generator.state = streams["action_space"]
    if hasattr(model, "action_noise"):
        model.action_noise = state["action_noise"]
