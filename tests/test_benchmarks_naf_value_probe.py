"""benchmarks/naf_value_probe.py: discounted returns, one row per step, and a line per window of steps."""

import sys

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG

from sb3_skilltree.naf import NAF
from tests.benchmark_helpers import load_benchmark


def test_discounted_returns() -> None:
    benchmark = load_benchmark("naf_value_probe")
    assert benchmark.discounted_returns([1.0, 1.0, 1.0], 0.5) == [1.75, 1.5, 1.0]
    assert benchmark.discounted_returns([], 0.99) == []


def test_value_trace_has_a_row_per_step() -> None:
    benchmark = load_benchmark("naf_value_probe")
    env = gym.make("SkillTree/CheetahBox-v0", box_height=None, terminate_when_flipped=True, flip_penalty=20.0)
    model = NAF("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=0)
    rows = benchmark.value_trace(model, env, episodes=2, seed=0, reward_scale=0.1, max_steps=30)
    assert rows.shape == (60, 7) and list(rows[:30, 0]) == list(range(30))
    # V is the network's value of each state; G follows G_t = r_t + gamma G_(t+1) on the scaled rewards
    assert np.all(rows[:, 4] <= rows[:, 5]) and np.all(rows[:, 4] > 0)  # P positive definite: eigenvalues > 0, sorted
    assert np.all((rows[:, 3] >= 0) & (rows[:, 3] <= 1))
    assert rows[0, 6] == pytest.approx(0.0, abs=0.2)  # the torso starts at x ~ 0


def test_main_prints_each_window(tmp_path, monkeypatch, capsys) -> None:
    benchmark = load_benchmark("naf_value_probe")
    env = gym.make("SkillTree/CheetahWalk-v0")
    NAF("MlpPolicy", env, policy_kwargs={"net_arch": [8], "batch_norm": True}, seed=0).save(tmp_path / "walker")
    argv = ["naf_value_probe.py", str(tmp_path / "walker.zip"), "--course", "SkillTree/CheetahWalk-v0", "--episodes", "1"]
    monkeypatch.setattr(sys, "argv", [*argv, "--max-steps", "160"])
    benchmark.main()
    lines = capsys.readouterr().out.splitlines()
    assert "gamma 0.99, reward x 0.1" in lines[0] and lines[1].split()[:4] == ["steps", "V", "G", "V"]
    assert [line.split()[0] for line in lines[2:]] == ["0-50", "50-150", "150-300"]  # no step past 160
    monkeypatch.setattr(sys, "argv", [*argv, "--reward-scale", "0"])
    with pytest.raises(SystemExit):
        benchmark.main()


def test_a_ddpg_models_value_is_its_critics_q_of_its_action() -> None:
    benchmark = load_benchmark("naf_value_probe")
    env = gym.make("SkillTree/CheetahWalk-v0")
    model = DDPG("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=0)
    rows = benchmark.value_trace(model, env, episodes=1, seed=0, reward_scale=1.0, max_steps=5)
    obs, _ = env.reset(seed=0)
    with th.no_grad():
        obs_tensor, _ = model.policy.obs_to_tensor(obs)
        expected = model.critic.q1_forward(obs_tensor, model.actor(obs_tensor))
    assert rows.shape == (5, 7) and rows[0, 1] == pytest.approx(float(expected))
    assert np.isnan(rows[:, 4:6]).all()
