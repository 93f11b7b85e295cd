"""Gymnasium spaces as strict JSON for skill files: Box (bounds stored once when constant, infinities as strings)
and Discrete."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces


def _encode_array(array: np.ndarray) -> Any:
    flat = array.ravel()
    if flat.size > 0 and np.all(flat == flat[0]):
        return {"fill": _encode_number(flat[0])}
    return {"values": [_encode_number(x) for x in flat]}


def _encode_number(x: Any) -> Any:
    value = x.item() if isinstance(x, np.generic) else x
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)  # "inf", "-inf", "nan": strict JSON has no such numbers
    return value


def _decode_array(data: Mapping[str, Any], shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    if "fill" in data:
        return np.full(shape, float(data["fill"]) if isinstance(data["fill"], str) else data["fill"], dtype=dtype)
    values = [float(v) if isinstance(v, str) else v for v in data["values"]]
    return np.asarray(values, dtype=dtype).reshape(shape)


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """
    :param space: A Box or Discrete space
    :return: Its JSON-able description
    """
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "shape": list(space.shape),
            "dtype": str(space.dtype),
            "low": _encode_array(space.low),
            "high": _encode_array(space.high),
        }
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    raise TypeError(f"Skill files support Box and Discrete spaces, not {space}")


def space_from_json(data: Mapping[str, Any]) -> spaces.Space:
    """
    :param data: Output of ``space_to_json``
    :return: The space
    """
    kind = data.get("type")
    if kind == "Box":
        shape = tuple(int(n) for n in data["shape"])
        dtype = np.dtype(data["dtype"])
        low, high = _decode_array(data["low"], shape, dtype), _decode_array(data["high"], shape, dtype)
        return spaces.Box(low=low, high=high, shape=shape, dtype=dtype)  # type: ignore[arg-type]
    if kind == "Discrete":
        return spaces.Discrete(int(data["n"]), start=int(data["start"]))
    raise ValueError(f"Unknown space type {kind!r} in skill file")
