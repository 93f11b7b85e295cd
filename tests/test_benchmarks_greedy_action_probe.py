"""benchmarks/greedy_action_probe.py: the greedy action, its transforms, and a line per transform."""

import sys

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG

from sb3_skilltree.naf import NAF
from tests.benchmark_helpers import load_benchmark


def test_transforms_rescale_or_saturate() -> None:
    benchmark = load_benchmark("greedy_action_probe")
    action = np.array([-0.8, 0.0, 0.5])
    transforms = benchmark.TRANSFORMS
    assert np.allclose(transforms["as is"](action), action)
    assert np.allclose(transforms["x0.7"](action), [-0.56, 0.0, 0.35])
    assert np.allclose(transforms["x1.5 clipped"](action), [-1.0, 0.0, 0.75])
    assert np.allclose(transforms["sign"](action), [-1.0, 0.0, 1.0])


def test_greedy_action_is_mu_or_the_actor() -> None:
    benchmark = load_benchmark("greedy_action_probe")
    env = gym.make("SkillTree/CheetahBox-v0", box_height=None)
    obs, _ = env.reset(seed=0)
    naf = NAF("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=0)
    ddpg = DDPG("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=0)
    with th.no_grad():
        obs_tensor, _ = naf.policy.obs_to_tensor(obs)
        mu = naf.policy.naf_net.mu_and_cholesky(obs_tensor)[0][0].numpy()
        pi = ddpg.actor(obs_tensor)[0].numpy()
    assert np.allclose(benchmark.greedy_action(naf, obs), mu) and np.allclose(benchmark.greedy_action(ddpg, obs), pi)


def test_run_episodes_compares_with_the_earlier_model() -> None:
    benchmark = load_benchmark("greedy_action_probe")
    env = gym.make("SkillTree/CheetahBox-v0", **benchmark.COURSE_KWARGS)
    model, other = (NAF("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=seed) for seed in (0, 1))
    itself = benchmark.run_episodes(model, env, benchmark.TRANSFORMS["as is"], 2, 0, 20, before=model)
    assert itself["shift"] == 0.0 and itself["saturated_before"] == itself["saturated"]
    assert 0.0 <= itself["cleared"] <= 1.0 and itself["flipped"] in (0.0, 0.5, 1.0)
    against = benchmark.run_episodes(model, env, benchmark.TRANSFORMS["as is"], 2, 0, 20, before=other)
    assert against["shift"] > 0.0 and against["return"] == pytest.approx(itself["return"])  # same actions stepped
    bang = benchmark.run_episodes(model, env, benchmark.TRANSFORMS["sign"], 1, 0, 20)
    assert bang["saturated"] == 1.0 and bang["magnitude"] == 1.0 and np.isnan(bang["shift"])


def test_main_prints_each_transform(tmp_path, monkeypatch, capsys) -> None:
    benchmark = load_benchmark("greedy_action_probe")
    env = gym.make("SkillTree/CheetahWalk-v0")
    for seed in (0, 1):
        DDPG("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=seed).save(tmp_path / f"ddpg{seed}")
    argv = ["greedy_action_probe.py", str(tmp_path / "ddpg1.zip"), "--algo", "DDPG", "--episodes", "1", "--max-steps", "10"]
    monkeypatch.setattr(sys, "argv", [*argv, "--before", str(tmp_path / "ddpg0.zip")])
    benchmark.main()
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines[2:6]] == ["as", "x0.7", "x1.5", "sign"]
    assert lines[6].startswith(f"against {tmp_path / 'ddpg0.zip'}") and "mean |a - a_before|" in lines[6]
    monkeypatch.setattr(sys, "argv", [*argv, "--episodes", "0"])
    with pytest.raises(SystemExit):
        benchmark.main()
