"""A skill's observation statistics: VecNormalize's formula, checked arguments, the mapping form."""

import numpy as np
import pytest

from sb3_skilltree.options import ObsNormalization
from sb3_skilltree.options.normalization import as_normalization


def test_normalization_formula():
    norm = ObsNormalization(mean=np.array([1.0, -1.0]), var=np.array([4.0, 0.25]), clip_obs=2.0, epsilon=0.0)
    out = norm(np.array([3.0, 10.0]))
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [1.0, 2.0])  # (3 - 1) / 2, clip((10 + 1) / 0.5)
    with pytest.raises(ValueError, match="shape"):
        ObsNormalization(mean=np.zeros(2), var=np.ones(3))
    with pytest.raises(ValueError, match="var >= 0"):
        ObsNormalization(mean=np.zeros(2), var=-np.ones(2))


def test_as_normalization_takes_a_mapping_and_names_bad_keys():
    norm = as_normalization({"mean": [0.0], "var": [1.0], "clip_obs": 5.0})
    assert isinstance(norm, ObsNormalization) and norm.clip_obs == 5.0
    assert as_normalization(norm) is norm and as_normalization(None) is None
    assert ObsNormalization(**norm.to_dict()).to_dict() == norm.to_dict()
    with pytest.raises(ValueError, match=r"got \['mean', 'scale'\]"):
        as_normalization({"mean": [0.0], "scale": [1.0]})
    with pytest.raises(TypeError, match="got list"):
        as_normalization([0.0, 1.0])
