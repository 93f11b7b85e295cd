import json
import math

import pytest
import torch as th

from sb3_skilltree.options.kwargs_json import decode_kwarg, encode_kwarg


def test_kwargs_round_trip_through_json_with_their_classes():
    kwargs = {"net_arch": (64, [32, 16]), "activation_fn": th.nn.Tanh, "optimizer_kwargs": {"eps": 1e-5}, "x": None}
    encoded = {k: encode_kwarg(v, k) for k, v in kwargs.items()}
    assert encoded["activation_fn"] == {"__class__": "torch.nn.modules.activation.Tanh"}
    decoded = {k: decode_kwarg(v) for k, v in json.loads(json.dumps(encoded)).items()}
    assert decoded == {**kwargs, "net_arch": [64, [32, 16]]}
    assert decoded["activation_fn"] is th.nn.Tanh


@pytest.mark.parametrize(
    "value, match",
    [
        (math.inf, r"'k' = inf is not finite"),
        ({"a": [math.nan]}, r"'k.a' = nan is not finite"),
        ({1: 2}, r"'k' has non-string keys"),
        (json.JSONDecoder, r"'k' = json.decoder.JSONDecoder is outside the classes a skill file may name"),
        (object(), r"'k' = <object object .*> \(object\) cannot be stored"),
    ],
)
def test_what_json_cannot_hold_is_refused_by_name(value, match):
    with pytest.raises(TypeError, match=match):
        encode_kwarg(value, "k")


@pytest.mark.parametrize(
    "value, match",
    [
        ({"__class__": "os.system"}, r"names class 'os.system', outside the allowed modules"),
        ({"__class__": "torch.nn.NoSuchLayer"}, r"names class 'torch.nn.NoSuchLayer', which does not exist"),
        ([{"x": {"__class__": 3}}], r"names class 3, outside the allowed modules"),
    ],
)
def test_a_file_cannot_name_other_classes(value, match):
    with pytest.raises(ValueError, match=match):
        decode_kwarg(value)
