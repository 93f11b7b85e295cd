"""Policy constructor kwargs as strict JSON for skill files: plain values, lists and dicts, and classes by dotted
name, re-imported only from an allow-list of modules (a file cannot make loading import arbitrary code)."""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

#: Classes in policy kwargs are stored by dotted name and re-imported only from these modules.
CLASS_MODULE_PREFIXES = ("torch.nn.", "torch.optim.", "stable_baselines3.common.torch_layers", "sb3_skilltree.naf.")
#: Constructor parameters that a skill file stores elsewhere or that a frozen skill does not need.
SKIPPED_POLICY_KWARGS = ("observation_space", "action_space", "lr_schedule")


def encode_kwarg(value: Any, key: str) -> Any:
    """
    :param value: A policy constructor kwarg: JSON-able values, lists, tuples, dicts with string keys, and classes from
        :data:`CLASS_MODULE_PREFIXES`
    :param key: Its name (for error messages)
    :return: Its JSON form (a class as ``{"__class__": "module.Name"}``, tuples as lists)
    :raises TypeError: A value outside those, a non-finite float or a dict with non-string keys (naming ``key``)
    """
    if isinstance(value, float) and not np.isfinite(value):
        raise TypeError(f"Policy kwarg {key!r} = {value} is not finite and cannot be stored in a skill file")
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple):
        return [encode_kwarg(v, key) for v in value]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError(f"Policy kwarg {key!r} has non-string keys: {value!r}")
        return {k: encode_kwarg(v, f"{key}.{k}") for k, v in value.items()}
    if isinstance(value, type):
        dotted = f"{value.__module__}.{value.__qualname__}"
        if not dotted.startswith(CLASS_MODULE_PREFIXES):
            raise TypeError(
                f"Policy kwarg {key!r} = {dotted} is outside the classes a skill file may name {CLASS_MODULE_PREFIXES}"
            )
        return {"__class__": dotted}
    raise TypeError(f"Policy kwarg {key!r} = {value!r} ({type(value).__name__}) cannot be stored in a skill file")


def decode_kwarg(value: Any) -> Any:
    """
    :param value: What :func:`encode_kwarg` returned, read back from JSON
    :return: The kwarg, its classes re-imported (only from :data:`CLASS_MODULE_PREFIXES`)
    :raises ValueError: A class outside those modules, or one that does not exist
    """
    if isinstance(value, list):
        return [decode_kwarg(v) for v in value]
    if isinstance(value, dict):
        if set(value) == {"__class__"}:
            return _resolve_class(value["__class__"])
        return {k: decode_kwarg(v) for k, v in value.items()}
    return value


def _resolve_class(dotted: str) -> type:
    if not isinstance(dotted, str) or not dotted.startswith(CLASS_MODULE_PREFIXES):
        raise ValueError(f"Skill file names class {dotted!r}, outside the allowed modules {CLASS_MODULE_PREFIXES}")
    module_name, _, qualname = dotted.rpartition(".")
    # Nested qualnames (A.B) are not needed by any supported policy; keep the lookup to module attributes.
    cls = getattr(importlib.import_module(module_name), qualname, None)
    if not isinstance(cls, type):
        raise ValueError(f"Skill file names class {dotted!r}, which does not exist")
    return cls
