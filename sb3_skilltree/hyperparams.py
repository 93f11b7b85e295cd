"""rl-zoo3-format hyperparameter files, read without ``eval``.

rl-zoo3 ``eval``s strings such as ``policy_kwargs: "dict(net_arch=[400, 300])"``; this reader parses them with
:mod:`ast` and accepts only literals, ``dict(...)`` calls and a short list of activation functions, and it resolves
``env_wrapper`` classes only from an allow-list of modules (:data:`WRAPPER_MODULES`, checked before anything is
imported), so a YAML file cannot run code. The result is ready for the algorithm's constructor, and
:func:`wrap_env` applies the wrappers.
"""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.utils import LinearSchedule
from torch import nn

from sb3_skilltree.common.checks import check_number
from sb3_skilltree.common.noise import DecayingNormalActionNoise

#: Activation functions a ``policy_kwargs`` string may name (as ``nn.X``, ``th.nn.X`` or ``torch.nn.X``).
ACTIVATIONS: dict[str, type[nn.Module]] = {
    name: getattr(nn, name) for name in ("ReLU", "Tanh", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Identity")
}
#: Keys this reader adds to the zoo's: normal noise whose std falls linearly from ``noise_std`` to ``noise_std_final``
#: over ``noise_decay_steps`` noisy steps (:class:`~sb3_skilltree.common.noise.DecayingNormalActionNoise`).
DECAY_KEYS = ("noise_std_final", "noise_decay_steps")
#: Keys of a zoo entry that are not constructor arguments.
ZOO_KEYS = frozenset(
    {"n_timesteps", "policy", "noise_type", "noise_std", "normalize", "n_envs", "env_wrapper", "frame_stack", *DECAY_KEYS}
)
#: Zoo keys this reader does not support (they need code).
UNSUPPORTED_KEYS = frozenset({"frame_stack", "callback", "vec_env_wrapper"})
#: Where ``env_wrapper`` classes may come from: this project's wrappers, Gymnasium's and SB3's (a module named here,
#: or one inside it). A name outside them is refused before anything is imported.
WRAPPER_MODULES = (
    "sb3_skilltree.wrappers",
    "gymnasium.wrappers",
    "stable_baselines3.common.atari_wrappers",
    "stable_baselines3.common.monitor",
)
#: A parsed ``env_wrapper`` entry: wrapper classes with their keyword arguments, innermost first.
Wrappers = list[tuple[type[gym.Wrapper], dict[str, Any]]]


class HyperparameterError(ValueError):
    """A hyperparameter file is malformed or names something the algorithm does not accept."""


def _literal(node: ast.expr, where: str) -> Any:
    """Evaluate a literal, list/tuple/dict display, ``dict(...)`` call or activation name; nothing else."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        value = _literal(node.operand, where)
        if isinstance(value, int | float):
            return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.List | ast.Tuple):
        items = [_literal(item, where) for item in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict):
        if any(key is None for key in node.keys):
            raise HyperparameterError(f"{where}: '**' unpacking is not allowed")
        return {_literal(key, where): _literal(value, where) for key, value in zip(node.keys, node.values, strict=True)}  # type: ignore[arg-type]
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {keyword.arg: _literal(keyword.value, where) for keyword in node.keywords if keyword.arg is not None}
    if isinstance(node, ast.Attribute) and node.attr in ACTIVATIONS and ast.unparse(node.value) in ("nn", "th.nn", "torch.nn"):
        return ACTIVATIONS[node.attr]
    raise HyperparameterError(
        f"{where}: {ast.unparse(node)!r} is not allowed; use literals, dict(...) and activations "
        f"({', '.join('nn.' + name for name in ACTIVATIONS)})"
    )


def parse_python_literal(text: str, where: str = "value") -> Any:
    """Parse a zoo-style string such as ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"`` safely.

    :param text: the string
    :param where: what to name in error messages (file and key)
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise HyperparameterError(f"{where}: cannot parse {text!r}: {error.msg}") from None
    return _literal(tree.body, where)


def learning_rate_schedule(rate: Any, where: str = "learning_rate") -> Any:
    """Read a zoo ``learning_rate``: a number stays as it is; ``"lin_<initial>"`` becomes rl-zoo3's linear
    schedule, from ``<initial>`` at the start of ``learn()`` to 0 at its end.

    :param rate: the value from the YAML file
    :param where: what to name in error messages (file and key)
    :return: a number or a :class:`~stable_baselines3.common.utils.LinearSchedule`
    """
    if not isinstance(rate, str):
        return rate
    if not rate.startswith("lin_"):
        raise HyperparameterError(f"{where} {rate!r}: a number or 'lin_<initial value>'")
    initial = parse_python_literal(rate[4:], where)
    if isinstance(initial, bool) or not isinstance(initial, int | float) or not initial > 0:
        raise HyperparameterError(f"{where} {rate!r}: the initial value after 'lin_' must be a positive number")
    return LinearSchedule(float(initial), 0.0, 1.0)


def read_zoo_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a zoo YAML file (safe loader; anchors and merge keys work) into ``{env_id: entry}``.

    :param path: the YAML file
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise HyperparameterError(f"{path}: malformed YAML: {error}") from None
    if not isinstance(data, dict) or not all(isinstance(entry, dict) for entry in data.values()):
        raise HyperparameterError(f"{path}: expected a mapping of env IDs to mappings of hyperparameters")
    return data


def wrapper_class(name: Any, where: str = "env_wrapper") -> type[gym.Wrapper]:
    """Resolve a dotted ``"module.Class"`` name from :data:`WRAPPER_MODULES` into a Gymnasium wrapper class.

    :param name: the dotted name, e.g. ``"sb3_skilltree.wrappers.ScaleReward"``
    :param where: what to name in error messages (file, entry and key)
    :raises HyperparameterError: not a dotted name, a module outside the allow-list (refused before importing it),
        no such class, or a class that is not a ``gymnasium.Wrapper``
    """
    if not isinstance(name, str) or "." not in name:
        raise HyperparameterError(f"{where}: a wrapper is named 'module.Class', got {name!r}")
    module_name, _, class_name = name.rpartition(".")
    allowed = any(module_name == module or module_name.startswith(module + ".") for module in WRAPPER_MODULES)
    if not allowed or not all(part.isidentifier() and not part.startswith("_") for part in name.split(".")):
        raise HyperparameterError(f"{where}: {name!r} is not allowed; wrappers come from {', '.join(WRAPPER_MODULES)}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise HyperparameterError(f"{where}: cannot import {module_name!r} for {name!r}: {error}") from None
    cls = getattr(module, class_name, None)
    if not (isinstance(cls, type) and issubclass(cls, gym.Wrapper)):
        raise HyperparameterError(f"{where}: {name!r} is not a gymnasium.Wrapper class")
    return cls


def parse_env_wrapper(spec: Any, where: str = "env_wrapper") -> Wrappers:
    """Read rl-zoo3's ``env_wrapper``: ``"module.Class"``, ``{"module.Class": {kwargs}}`` or a list of those.

    :param spec: the value from the YAML file
    :param where: what to name in error messages (file, entry and key)
    :return: the wrapper classes (see :func:`wrapper_class`) and their keyword arguments, innermost first
    :raises HyperparameterError: a malformed value or a wrapper :func:`wrapper_class` refuses
    """
    items = spec if isinstance(spec, list) else [spec]
    wrappers: Wrappers = []
    for item in items:
        if isinstance(item, dict):
            if len(item) != 1:
                raise HyperparameterError(f"{where}: one 'module.Class' per mapping, got {item!r}")
            ((name, kwargs),) = item.items()
            kwargs = {} if kwargs is None else kwargs
            if not (isinstance(kwargs, dict) and all(isinstance(key, str) for key in kwargs)):
                raise HyperparameterError(f"{where}: the arguments of {name!r} must be a mapping by name, got {kwargs!r}")
            wrappers.append((wrapper_class(name, where), dict(kwargs)))
        elif isinstance(item, str):
            wrappers.append((wrapper_class(item, where), {}))
        else:
            raise HyperparameterError(
                f"{where}: 'module.Class', {{'module.Class': {{kwargs}}}} or a list of them, got {item!r}"
            )
    return wrappers


def wrap_env(env: gym.Env, wrappers: Wrappers) -> gym.Env:
    """Apply a parsed ``env_wrapper`` entry, the first wrapper innermost (as rl-zoo3 does).

    Wrap outside ``Monitor`` so that logged and evaluated returns stay those of the task (rl-zoo3 and SB3's
    ``make_vec_env`` put ``env_wrapper`` / ``wrapper_class`` there too).

    :param env: the environment
    :param wrappers: what :func:`parse_env_wrapper` (or ``algorithm_kwargs``'s ``zoo["env_wrapper"]``) gave
    :return: the wrapped environment
    """
    for cls, kwargs in wrappers:
        env = cls(env, **kwargs)
    return env


def algorithm_kwargs(
    algorithm: type, env_id: str, path: str | Path, n_actions: int | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Constructor kwargs for ``algorithm`` from the zoo file's entry for ``env_id`` (else its ``default``).

    :param algorithm: the SB3 algorithm class (its constructor's signature decides what is accepted)
    :param env_id: the entry to read
    :param path: the YAML file
    :param n_actions: action dimension, needed when the entry sets ``noise_type``
    :return: ``(kwargs, zoo)``: constructor kwargs, and the zoo-only settings (``n_timesteps``, ``policy``,
        ``normalize``, ``n_envs``, and ``env_wrapper`` parsed by :func:`parse_env_wrapper`: apply it with
        :func:`wrap_env`)
    :raises HyperparameterError: unknown key (naming the file, the key and the allowed keys), bad value
    """
    return entry_kwargs(algorithm, zoo_entry(path, env_id), f"{path}: [{env_id}]", n_actions)


def constructor_arguments(algorithm: type) -> set[str]:
    """The keyword arguments of ``algorithm``'s constructor that hyperparameters may set (not ``policy``, ``env``).

    :param algorithm: an SB3 algorithm class
    """
    return set(inspect.signature(algorithm).parameters) - {"env", "policy", "_init_setup_model"}


def zoo_entry(path: str | Path, env_id: str) -> dict[str, Any]:
    """The zoo file's entry for ``env_id``, else its ``default`` entry, as read (nothing parsed yet).

    :param path: the YAML file
    :param env_id: the entry to read
    :raises HyperparameterError: neither entry exists (listing the entries)
    """
    entries = read_zoo_file(path)
    if env_id in entries:
        return dict(entries[env_id])
    if "default" in entries:
        return dict(entries["default"])
    raise HyperparameterError(f"{path}: no entry for {env_id!r} and no 'default' entry; entries: {sorted(entries)}")


def entry_kwargs(
    algorithm: type, entry: dict[str, Any], where: str, n_actions: int | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Constructor kwargs for ``algorithm`` from one zoo entry (what :func:`algorithm_kwargs` does once it has it).

    :param algorithm: the SB3 algorithm class (its constructor's signature decides what is accepted)
    :param entry: the entry, as read from the YAML file (not modified)
    :param where: what to name in error messages (file and entry)
    :param n_actions: action dimension, needed when the entry sets ``noise_type``
    :return: ``(kwargs, zoo)`` as :func:`algorithm_kwargs` returns them
    :raises HyperparameterError: unknown key (naming the key and the allowed keys), bad value
    """
    entry = dict(entry)
    accepted = constructor_arguments(algorithm)
    for key in entry:
        if key in UNSUPPORTED_KEYS:
            raise HyperparameterError(f"{where} key {key!r} needs code and is not supported by this reader")
        if key not in accepted and key not in ZOO_KEYS:
            raise HyperparameterError(
                f"{where} {algorithm.__name__} does not accept {key!r}; allowed: {sorted(accepted | ZOO_KEYS)}"
            )
    zoo = {key: entry.pop(key) for key in list(entry) if key in ZOO_KEYS}
    if "env_wrapper" in zoo:
        zoo["env_wrapper"] = parse_env_wrapper(zoo["env_wrapper"], f"{where} env_wrapper")
    if isinstance(entry.get("policy_kwargs"), str):
        entry["policy_kwargs"] = parse_python_literal(entry["policy_kwargs"], f"{where} policy_kwargs")
    if "learning_rate" in entry:
        entry["learning_rate"] = learning_rate_schedule(entry["learning_rate"], f"{where} learning_rate")
    for key in ("train_freq",):
        if isinstance(entry.get(key), list):
            entry[key] = tuple(entry[key])
    noise_type = zoo.pop("noise_type", None)
    decay = {key: zoo.pop(key) for key in DECAY_KEYS if key in zoo}
    if noise_type is not None and n_actions is None:
        raise HyperparameterError(f"{where} noise_type needs the action dimension (n_actions)")
    noise = action_noise(noise_type, zoo.pop("noise_std", 0.1), n_actions or 0, decay, where)
    if noise is not None:
        entry["action_noise"] = noise
    return entry, zoo


def action_noise(noise_type: str | None, std: Any, n_actions: int, decay: dict[str, Any], where: str) -> ActionNoise | None:
    """The action noise a zoo entry's ``noise_type`` and ``noise_std`` (and this reader's :data:`DECAY_KEYS`) ask for.

    :param noise_type: ``"normal"``, ``"ornstein-uhlenbeck"`` or None (no noise)
    :param std: the noise's standard deviation (with ``decay``, at the first step)
    :param n_actions: action dimension
    :param decay: the entry's ``noise_std_final`` and ``noise_decay_steps``, both or neither (empty)
    :param where: what to name in error messages (file and entry)
    :raises HyperparameterError: an unknown noise type, or decay keys without normal noise, one of them alone or out
        of range
    """
    if decay and (noise_type != "normal" or len(decay) != len(DECAY_KEYS)):
        raise HyperparameterError(
            f"{where} {' and '.join(decay)}: a decaying noise needs noise_type: normal and both of {list(DECAY_KEYS)}"
        )
    if noise_type is None:
        return None
    noises = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}
    if noise_type not in noises:
        raise HyperparameterError(f"{where} noise_type {noise_type!r}; allowed: {sorted(noises)}")
    try:
        mean, sigma = np.zeros(n_actions), check_number("noise_std", std, 0) * np.ones(n_actions)
        if not decay:
            return noises[noise_type](mean, sigma)
        final = check_number("noise_std_final", decay["noise_std_final"], 0) * np.ones(n_actions)
        return DecayingNormalActionNoise(mean, sigma, final, decay["noise_decay_steps"])
    except (TypeError, ValueError) as error:
        raise HyperparameterError(f"{where} {error}") from None
