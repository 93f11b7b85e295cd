import pickle

import numpy as np
import pytest
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import VectorizedActionNoise

from sb3_skilltree.common.noise import DecayingNormalActionNoise


def make_noise(**kwargs):
    arguments = {"mean": np.zeros(2), "sigma": np.full(2, 0.5), "final_sigma": np.full(2, 0.1), "decay_steps": 4}
    return DecayingNormalActionNoise(**{**arguments, **kwargs})


def test_sigma_falls_linearly_then_holds():
    noise = make_noise()
    sigmas = []
    for _ in range(7):
        sigmas.append(noise.sigma[0])
        noise()
    np.testing.assert_allclose(sigmas, [0.5, 0.4, 0.3, 0.2, 0.1, 0.1, 0.1])
    assert noise.draws == 7


def test_draws_follow_the_scheduled_std():
    np.random.seed(0)
    noise = make_noise(sigma=np.full(2, 2.0), final_sigma=np.zeros(2), decay_steps=10_000)
    first = np.array([noise() for _ in range(1000)])
    for _ in range(9000):
        noise()
    last = np.array([noise() for _ in range(100)])
    assert first.dtype == np.float32 and first.shape == (1000, 2)
    assert 1.7 < first.std() < 2.1  # std 2.0 falling to 1.8 over the first 1000 draws
    np.testing.assert_array_equal(last, 0.0)


def test_reset_does_not_rewind_and_pickling_keeps_the_count():
    noise = make_noise()
    noise()
    noise()
    noise.reset()
    restored = pickle.loads(pickle.dumps(noise))
    np.testing.assert_allclose(restored.sigma, [0.3, 0.3])
    assert "draws=2" in repr(restored)


def test_an_sb3_model_draws_once_a_step_warm_up_included(tmp_path):
    noise = make_noise(mean=np.zeros(1), sigma=np.ones(1), final_sigma=np.zeros(1), decay_steps=50)
    model = DDPG("MlpPolicy", "Pendulum-v1", action_noise=noise, learning_starts=20, seed=0, policy_kwargs={"net_arch": [8]})
    model.learn(30)
    assert model.action_noise.draws == 30
    model.save(tmp_path / "model")
    assert DDPG.load(tmp_path / "model").action_noise.draws == 30


def test_vectorized_copies_count_their_own_draws():
    vectorized = VectorizedActionNoise(make_noise(), n_envs=3)
    vectorized()
    assert [noise.draws for noise in vectorized.noises] == [1, 1, 1]


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"final_sigma": np.full(3, 0.1)}, ValueError, "one shape"),
        ({"sigma": np.full(2, -0.5)}, ValueError, "sigma must be >= 0"),
        ({"final_sigma": np.array([0.1, np.nan])}, ValueError, "final_sigma must be finite"),
        ({"decay_steps": 0}, ValueError, "decay_steps must be an integer >= 1"),
        ({"decay_steps": 2.5}, TypeError, "decay_steps must be an integer"),
    ],
)
def test_bad_arguments_name_the_culprit(kwargs, error, match):
    with pytest.raises(error, match=match):
        make_noise(**kwargs)
