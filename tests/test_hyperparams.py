from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DDPG, DQN, TD3
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise
from torch import nn

from sb3_skilltree import hyperparams
from sb3_skilltree.common.noise import DecayingNormalActionNoise
from sb3_skilltree.hyperparams import (
    HyperparameterError,
    algorithm_kwargs,
    entry_kwargs,
    learning_rate_schedule,
    parse_env_wrapper,
    parse_python_literal,
    read_zoo_file,
    wrap_env,
)
from sb3_skilltree.naf import NAF
from sb3_skilltree.wrappers import ScaleReward

ZOO = Path(__file__).resolve().parents[1] / "zoo_hyperparams"
COURSES = [
    "SkillTree/CheetahWalk-v0",
    "SkillTree/CheetahBox-v0",
    "SkillTree/CheetahSlope-v0",
    "SkillTree/CheetahSlopeRunUp-v0",
    "SkillTree/CheetahSteps-v0",
]


def test_parse_policy_kwargs_without_eval():
    assert parse_python_literal("dict(net_arch=[400, 300])") == {"net_arch": [400, 300]}
    parsed = parse_python_literal("dict(net_arch=dict(pi=[64], qf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-2)")
    assert parsed == {"net_arch": {"pi": [64], "qf": [64, 64]}, "activation_fn": nn.Tanh, "log_std_init": -2}
    for hostile in ("__import__('os').system('true')", "dict(x=open('f'))", "nn.Module.__subclasses__()", "lambda: 1"):
        with pytest.raises(HyperparameterError, match="not allowed"):
            parse_python_literal(hostile, "policy_kwargs")


@pytest.mark.parametrize("algorithm", [DDPG, TD3])
@pytest.mark.parametrize("env_id", [*COURSES, "HalfCheetah-v5", "Pendulum-v1"])
def test_ddpg_and_td3_files_cover_every_course(env_id, algorithm):
    kwargs, zoo = algorithm_kwargs(algorithm, env_id, ZOO / f"{algorithm.__name__.lower()}.yml", n_actions=6)
    assert zoo["n_timesteps"] > 0 and zoo["policy"] == "MlpPolicy"
    assert isinstance(kwargs["action_noise"], NormalActionNoise)
    assert kwargs["policy_kwargs"]["net_arch"]


@pytest.mark.parametrize("algorithm", ["ddpg", "naf", "td3", "dqn"])
def test_every_file_has_an_explicit_entry_per_course_and_a_default(algorithm):
    entries = read_zoo_file(ZOO / f"{algorithm}.yml")
    expected = {*COURSES, "default"} | (set() if algorithm == "dqn" else {"HalfCheetah-v5", "Pendulum-v1"})
    assert expected <= set(entries)


@pytest.mark.parametrize("env_id", COURSES)
def test_dqn_file_covers_every_course(env_id):
    kwargs, zoo = algorithm_kwargs(DQN, env_id, ZOO / "dqn.yml")
    assert kwargs["gamma"] == 0.99 and zoo["n_timesteps"] > 0


def test_unknown_key_names_file_key_and_allowed(tmp_path):
    path = tmp_path / "bad.yml"
    path.write_text("SkillTree/CheetahBox-v0:\n  learning_rat: 0.001\n  n_timesteps: 10\n")
    with pytest.raises(HyperparameterError, match=r"bad.yml: \[SkillTree/CheetahBox-v0\] DDPG does not accept 'learning_rat'"):
        algorithm_kwargs(DDPG, "SkillTree/CheetahBox-v0", path, n_actions=6)


def test_malformed_yaml_and_missing_entry(tmp_path):
    path = tmp_path / "broken.yml"
    path.write_text("a: [1, 2\n")
    with pytest.raises(HyperparameterError, match=r"broken\.yml: malformed YAML"):
        read_zoo_file(path)
    path.write_text("Pendulum-v1:\n  n_timesteps: 10\n")
    with pytest.raises(HyperparameterError, match="no entry for 'SkillTree/CheetahBox-v0'"):
        algorithm_kwargs(DDPG, "SkillTree/CheetahBox-v0", path)
    path.write_text("Pendulum-v1:\n  noise_type: pink\n")
    with pytest.raises(HyperparameterError, match="noise_type 'pink'"):
        algorithm_kwargs(DDPG, "Pendulum-v1", path, n_actions=1)


def test_decaying_noise_keys(tmp_path):
    entry = {"noise_type": "normal", "noise_std": 0.5, "noise_std_final": 0.1, "noise_decay_steps": 1000}
    kwargs, zoo = entry_kwargs(NAF, entry, "naf.yml: [X]", n_actions=2)
    noise = kwargs["action_noise"]
    assert isinstance(noise, DecayingNormalActionNoise) and noise.decay_steps == 1000 and not zoo
    np.testing.assert_allclose(noise.sigma, [0.5, 0.5])
    np.testing.assert_allclose(noise.final_sigma, [0.1, 0.1])


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ({"noise_type": "normal", "noise_std_final": 0.1}, r"noise_std_final: a decaying noise needs .* both of"),
        ({"noise_std_final": 0.1, "noise_decay_steps": 10}, "needs noise_type: normal"),
        ({"noise_type": "ornstein-uhlenbeck", "noise_std_final": 0.1, "noise_decay_steps": 10}, "needs noise_type: normal"),
        (
            {"noise_type": "normal", "noise_std_final": "low", "noise_decay_steps": 10},
            "noise_std_final must be a number, got str",
        ),
        (
            {"noise_type": "normal", "noise_std_final": -0.1, "noise_decay_steps": 10},
            r"noise_std_final must be in \[0, inf\), got -0\.1",
        ),
        ({"noise_type": "normal", "noise_std": -0.5}, r"noise_std must be in \[0, inf\), got -0\.5"),
        ({"noise_type": "normal", "noise_std": float("nan")}, r"noise_std must be in \[0, inf\), got nan"),
        ({"noise_type": "normal", "noise_std": "wide"}, r"noise_std must be a number, got str \('wide'\)"),
        ({"noise_type": "normal", "noise_std_final": 0.1, "noise_decay_steps": 0}, "decay_steps must be an integer >= 1"),
    ],
)
def test_decaying_noise_bad_keys_name_the_entry(entry, match):
    with pytest.raises(HyperparameterError, match=rf"naf\.yml: \[X\] .*{match}"):
        entry_kwargs(NAF, entry, "naf.yml: [X]", n_actions=2)


def test_linear_schedule(tmp_path):
    path = tmp_path / "lin.yml"
    path.write_text("Pendulum-v1:\n  learning_rate: lin_1e-3\n")
    kwargs, _ = algorithm_kwargs(DDPG, "Pendulum-v1", path)
    assert kwargs["learning_rate"](1.0) == pytest.approx(1e-3) and kwargs["learning_rate"](0.5) == pytest.approx(5e-4)


def test_learning_rate_schedule_values():
    assert learning_rate_schedule(3e-4) == 3e-4
    schedule = learning_rate_schedule("lin_2e-3")
    assert schedule(1.0) == pytest.approx(2e-3) and schedule(0.25) == pytest.approx(5e-4) and schedule(0.0) == 0.0


@pytest.mark.parametrize("rate", ["cos_1e-3", "lin_", "lin_-1e-3", "lin_0", "lin_True", "lin_[1]", "lin_abc"])
def test_learning_rate_schedule_bad(rate):
    with pytest.raises(HyperparameterError, match=r"naf\.yml: \[X\] learning_rate"):
        learning_rate_schedule(rate, "naf.yml: [X] learning_rate")


def test_env_wrapper_of_the_naf_file_is_parsed_and_applied_outside_monitor():
    kwargs, zoo = algorithm_kwargs(NAF, "HalfCheetah-v5", ZOO / "naf.yml", n_actions=6)
    assert "env_wrapper" not in kwargs
    assert zoo["env_wrapper"] == [(ScaleReward, {"scale": 0.1})]
    env = wrap_env(Monitor(gym.make("Pendulum-v1")), zoo["env_wrapper"])
    assert isinstance(env, ScaleReward) and env.scale == 0.1 and isinstance(env.env, Monitor)
    plain = Monitor(gym.make("Pendulum-v1"))
    env.reset(seed=0)
    plain.reset(seed=0)
    action = env.action_space.sample()
    assert env.step(action)[1] == pytest.approx(0.1 * plain.step(action)[1])
    # entries without env_wrapper give none
    assert "env_wrapper" not in algorithm_kwargs(NAF, "Pendulum-v1", ZOO / "naf.yml", n_actions=1)[1]


def test_env_wrapper_forms_and_order():
    # A string, a mapping to kwargs (or to nothing) and a list of those; the first wrapper is the innermost
    assert parse_env_wrapper("gymnasium.wrappers.ClipAction") == [(gym.wrappers.ClipAction, {})]
    assert parse_env_wrapper({"gymnasium.wrappers.TimeLimit": {"max_episode_steps": 5}}) == [
        (gym.wrappers.TimeLimit, {"max_episode_steps": 5})
    ]
    wrappers = parse_env_wrapper(
        [
            "gymnasium.wrappers.ClipAction",
            {"sb3_skilltree.wrappers.ScaleReward": {"scale": 2.0}},
            {"gymnasium.wrappers.ClipAction": None},
        ]
    )
    assert [cls for cls, _ in wrappers] == [gym.wrappers.ClipAction, ScaleReward, gym.wrappers.ClipAction]
    env = wrap_env(gym.make("Pendulum-v1"), wrappers)
    assert isinstance(env, gym.wrappers.ClipAction) and isinstance(env.env, ScaleReward) and env.env.scale == 2.0
    assert parse_env_wrapper([]) == []
    monitor = parse_env_wrapper("stable_baselines3.common.monitor.Monitor")
    assert monitor == [(Monitor, {})]


@pytest.mark.parametrize(
    "spec, match",
    [
        ("os.system", "'os.system' is not allowed"),
        ("subprocess.Popen", "not allowed"),
        ({"builtins.eval": {"x": 1}}, "'builtins.eval' is not allowed"),
        ("sb3_skilltree.wrappers.math", "not a gymnasium.Wrapper"),  # a module the wrappers module imports
        ("sb3_skilltree.wrappers.gym.Wrapper", "cannot import"),  # no reaching through an imported name
        ("gymnasium.wrappers.__builtins__", "not allowed"),
        ("sb3_skilltree.wrappers.NoSuchWrapper", "not a gymnasium.Wrapper"),
        ("stable_baselines3.common.atari_wrappers.np", "not a gymnasium.Wrapper"),
        ("sb3_skilltree.hyperparams.HyperparameterError", "not allowed"),
        ("ScaleReward", "'module.Class'"),
        (42, "'module.Class'"),
        ([["gymnasium.wrappers.ClipAction"]], "or a list of them"),
        ({"gymnasium.wrappers.ClipAction": None, "gymnasium.wrappers.TimeLimit": None}, "one 'module.Class' per mapping"),
        ({"sb3_skilltree.wrappers.ScaleReward": [0.1]}, "must be a mapping by name"),
        ({"sb3_skilltree.wrappers.ScaleReward": {1: 0.1}}, "must be a mapping by name"),
    ],
)
def test_env_wrapper_refuses_what_is_not_an_allowed_wrapper(spec, match, monkeypatch):
    imported = []
    import_module = hyperparams.importlib.import_module

    def spy(name: str):
        imported.append(name)
        return import_module(name)

    monkeypatch.setattr(hyperparams.importlib, "import_module", spy)
    with pytest.raises(HyperparameterError, match=match):
        parse_env_wrapper(spec, "naf.yml: [X] env_wrapper")
    # Nothing outside the allow-list was imported
    assert all(name.startswith(hyperparams.WRAPPER_MODULES) for name in imported), imported


def test_env_wrapper_error_names_the_file_entry_and_key(tmp_path):
    path = tmp_path / "bad.yml"
    path.write_text("Pendulum-v1:\n  env_wrapper: os.system\n")
    with pytest.raises(HyperparameterError, match=r"bad\.yml: \[Pendulum-v1\] env_wrapper: 'os\.system' is not allowed"):
        algorithm_kwargs(DDPG, "Pendulum-v1", path)
    path.write_text("Pendulum-v1:\n  env_wrapper:\n    - sb3_skilltree.wrappers.Missing\n")
    with pytest.raises(HyperparameterError, match=r"\[Pendulum-v1\] env_wrapper: 'sb3_skilltree\.wrappers\.Missing'"):
        algorithm_kwargs(DDPG, "Pendulum-v1", path)


def test_entry_kwargs_reads_one_entry_without_changing_it():
    entry = {
        "n_timesteps": 10,
        "policy": "MlpPolicy",
        "learning_rate": "lin_1e-3",
        "env_wrapper": "gymnasium.wrappers.ClipAction",
    }
    kwargs, zoo = entry_kwargs(DDPG, entry, "here: [X]")
    assert kwargs["learning_rate"](1.0) == pytest.approx(1e-3) and zoo["env_wrapper"] == [(gym.wrappers.ClipAction, {})]
    assert entry["env_wrapper"] == "gymnasium.wrappers.ClipAction" and entry["learning_rate"] == "lin_1e-3"
    with pytest.raises(HyperparameterError, match=r"here: \[X\] DDPG does not accept 'frobnicate'"):
        entry_kwargs(DDPG, {"frobnicate": 1}, "here: [X]")
