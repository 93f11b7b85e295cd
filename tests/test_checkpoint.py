"""learn_resumable: periodic checkpoints, a clean stop on SIGINT/SIGTERM, and resuming where training stopped."""

import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG, DQN, SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.save_util import load_from_pkl

from sb3_skilltree import NAF, OptionsWrapper, Skill, SMDPReplayBuffer
from sb3_skilltree import checkpoint as checkpoint_module
from sb3_skilltree.checkpoint import TrainingInterrupted, learn_resumable, read_checkpoint

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = textwrap.dedent(
    """
    import sys

    import torch as th

    th.set_num_threads(1)
    from stable_baselines3 import DDPG

    from sb3_skilltree.checkpoint import TrainingInterrupted, learn_resumable


    def make():
        return DDPG("MlpPolicy", "Pendulum-v1", learning_starts=100, train_freq=4, buffer_size=5000, batch_size=32,
                    policy_kwargs=dict(net_arch=[32, 32]), seed=0, device="cpu")


    try:
        model = learn_resumable(make, 3000, sys.argv[1], checkpoint_freq=250)
    except TrainingInterrupted as error:
        print(f"interrupted at {error.num_timesteps}", flush=True)
        sys.exit(128 + error.signum)
    print(f"finished at {model.num_timesteps}", flush=True)
    """
)


def _buffer(directory: Path):
    return load_from_pkl(directory / "replay_buffer.pkl")


def _run(script: Path, directory: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(script), str(directory)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_subprocess_interrupted_by_signal_resumes(tmp_path, signum):
    script, directory = tmp_path / "train.py", tmp_path / "checkpoints"
    script.write_text(SCRIPT)
    process = _run(script, directory)
    deadline = time.monotonic() + 120
    try:
        while (state := read_checkpoint(directory)) is None or state["num_timesteps"] < 500:
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no checkpoint at >= 500 steps within 120 s"
            time.sleep(0.05)
        process.send_signal(signum)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 128 + signum, err
    state = read_checkpoint(directory)
    assert state is not None and not state["complete"] and state["algorithm"] == "DDPG"
    stopped = state["num_timesteps"]
    assert out.strip() == f"interrupted at {stopped}" and 500 <= stopped < 3000
    assert stopped % 4 == 0  # train_freq=4: checkpoints sit between rollouts
    before = _buffer(directory)
    assert before.pos == stopped  # every step of the checkpoint is in its buffer, and no more

    process = _run(script, directory)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert out.strip() == "finished at 3000"
    state = read_checkpoint(directory)
    assert state is not None and state["complete"] and state["num_timesteps"] == 3000
    after = _buffer(directory)
    assert after.pos == 3000 and not after.full
    for name in ("observations", "actions", "rewards", "next_observations", "dones"):
        np.testing.assert_array_equal(getattr(after, name)[:stopped], getattr(before, name)[:stopped])
    assert not np.array_equal(after.observations[stopped], before.observations[0])  # reseeded: not the first reset again

    # A rerun after completion trains nothing and writes nothing.
    mtimes = {path.name: path.stat().st_mtime_ns for path in directory.iterdir()}
    model = learn_resumable(
        lambda: DDPG("MlpPolicy", "Pendulum-v1", buffer_size=5000, policy_kwargs=dict(net_arch=[32, 32]), device="cpu"),
        3000,
        directory,
        checkpoint_freq=250,
    )
    assert model.num_timesteps == 3000 and model.replay_buffer is not None and model.replay_buffer.pos == 3000
    assert {path.name: path.stat().st_mtime_ns for path in directory.iterdir()} == mtimes


def pendulum(algorithm, **kwargs):
    params = dict(learning_starts=50, buffer_size=1000, batch_size=16, policy_kwargs=dict(net_arch=[16]), seed=0)
    return lambda: algorithm("MlpPolicy", "Pendulum-v1", device="cpu", **{**params, **kwargs})


class SignalAt(BaseCallback):
    """Sends ``signum`` to this process at step ``at`` (what Ctrl-C or ``kill`` would do)."""

    def __init__(self, at: int, signum: int = signal.SIGTERM) -> None:
        super().__init__()
        self.at, self.signum = at, signum

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            os.kill(os.getpid(), self.signum)
        return True


def smdp_dqn():
    env = gym.make("Pendulum-v1")
    skills = [
        Skill(DDPG("MlpPolicy", env, policy_kwargs=dict(net_arch=[4]), seed=i, device="cpu"), f"s{i}", 1 + 2 * i)
        for i in range(2)
    ]
    options = OptionsWrapper(env, skills, option_steps=3, gamma=0.9)
    return DQN(
        "MlpPolicy",
        options,
        learning_starts=20,
        buffer_size=500,
        batch_size=16,
        gamma=0.9,
        replay_buffer_class=SMDPReplayBuffer,
        replay_buffer_kwargs=dict(gamma=0.9),
        policy_kwargs=dict(net_arch=[16]),
        seed=0,
        device="cpu",
    )


FACTORIES = {
    "ddpg": pendulum(DDPG),
    "td3": pendulum(TD3),
    "sac": pendulum(SAC),
    "naf": pendulum(NAF),
    "dqn": lambda: DQN(
        "MlpPolicy",
        "CartPole-v1",
        learning_starts=50,
        buffer_size=1000,
        batch_size=16,
        policy_kwargs=dict(net_arch=[16]),
        device="cpu",
        seed=0,
    ),
    "dqn-smdp": smdp_dqn,
}


@pytest.mark.parametrize("name", list(FACTORIES))
def test_interrupt_and_resume_in_process(tmp_path, name):
    factory, total = FACTORIES[name], 200
    previous = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with pytest.raises(TrainingInterrupted, match="SIGTERM at step 120 of 200") as info:
        learn_resumable(factory, total, tmp_path, checkpoint_freq=50, callback=SignalAt(120))
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == previous  # handlers restored
    assert info.value.num_timesteps == 120 and info.value.checkpoint_dir == tmp_path and info.value.signum == signal.SIGTERM
    # DQN's train_freq is 4: its rollouts end at multiples of 4 (120 is one).
    state = read_checkpoint(tmp_path)
    assert state is not None and state["num_timesteps"] == 120 and not state["complete"]
    before = _buffer(tmp_path)
    assert before.pos == 120

    steps: list[int] = []
    model = learn_resumable(factory, total, tmp_path, checkpoint_freq=50, callback=lambda local, _: steps.append(1) or True)
    assert model.num_timesteps == total and len(steps) == total - 120  # only the rest was trained
    assert type(model).__name__ == state["algorithm"]
    buffer = model.replay_buffer
    assert buffer is not None and buffer.pos == total and type(buffer) is type(before)
    for field in ("observations", "actions", "rewards"):
        np.testing.assert_array_equal(getattr(buffer, field)[:120], getattr(before, field)[:120])
    if name == "dqn-smdp":
        assert isinstance(buffer, SMDPReplayBuffer) and buffer.gamma == 0.9
        np.testing.assert_array_equal(buffer.discounts[:120], before.discounts[:120])
        assert np.all(buffer.discounts[:total] < 1)  # the resumed part stores its discounts too
    final = read_checkpoint(tmp_path)
    assert final is not None and final["complete"] and final["num_timesteps"] == total


def test_periodic_checkpoints_and_complete_checkpoint(tmp_path):
    seen: list[int] = []

    class Watch(BaseCallback):
        def _on_rollout_start(self) -> None:
            state = read_checkpoint(tmp_path)
            seen.append(state["num_timesteps"] if state else 0)

        def _on_step(self) -> bool:
            return True

    model = learn_resumable(pendulum(DDPG), 230, tmp_path, checkpoint_freq=100, callback=[Watch()])
    assert sorted(set(seen)) == [0, 100, 200] and model.num_timesteps == 230
    state = read_checkpoint(tmp_path)
    assert state is not None and state["complete"] and state["num_timesteps"] == 230 and state["total_timesteps"] == 230
    names = ["checkpoint.json", "model.zip", "replay_buffer.pkl", "run_state.pkl"]
    assert sorted(path.name for path in tmp_path.iterdir()) == names


def test_extra_state_round_trip(tmp_path):
    counter = {"steps": 0}

    class Count(BaseCallback):
        def _on_step(self) -> bool:
            counter["steps"] += 1
            return True

    def extra():
        return {"steps": counter["steps"], "note": "x"}

    restored: list[dict] = []

    def restore(state):
        restored.append(state)
        counter["steps"] = state["steps"]

    with pytest.raises(TrainingInterrupted):
        learn_resumable(
            pendulum(DDPG), 200, tmp_path, 50, [Count(), SignalAt(80)], extra_state=extra, restore_extra_state=restore
        )
    state = read_checkpoint(tmp_path)
    assert state is not None and state["extra"] == {"steps": 80, "note": "x"} and not restored
    counter["steps"] = -1000  # a fresh process would start from 0: the checkpoint's value wins
    learn_resumable(pendulum(DDPG), 200, tmp_path, 50, Count(), extra_state=extra, restore_extra_state=restore)
    assert restored == [{"steps": 80, "note": "x"}] and counter["steps"] == 200
    assert read_checkpoint(tmp_path)["extra"] == {"steps": 200, "note": "x"}  # type: ignore[index]
    learn_resumable(pendulum(DDPG), 200, tmp_path, 50, extra_state=extra, restore_extra_state=restore)
    assert restored[-1] == {"steps": 200, "note": "x"}  # restored also when nothing is left to train


def test_extra_state_must_be_json(tmp_path):
    with pytest.raises(TypeError, match="JSON serializable"):
        learn_resumable(pendulum(DDPG), 100, tmp_path, 50, extra_state=lambda: {"a": object()})
    assert read_checkpoint(tmp_path) is None and not (tmp_path / "model.zip").exists()


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(total_timesteps=0), ValueError, "total_timesteps must be an integer >= 1, got 0"),
        (dict(total_timesteps=-5), ValueError, "total_timesteps"),
        (dict(total_timesteps=10.0), TypeError, "total_timesteps must be an integer >= 1, got float"),
        (dict(total_timesteps=True), TypeError, "total_timesteps"),
        (dict(checkpoint_freq=0), ValueError, "checkpoint_freq must be an integer >= 1, got 0"),
        (dict(checkpoint_freq=-1), ValueError, "checkpoint_freq"),
        (dict(checkpoint_freq="50"), TypeError, "checkpoint_freq"),
    ],
)
def test_bad_arguments_fail_before_building_a_model(tmp_path, kwargs, error, match):
    def factory():
        raise AssertionError("must not be called")

    with pytest.raises(error, match=match):
        learn_resumable(factory, **{"total_timesteps": 100, "checkpoint_dir": tmp_path, **kwargs})


@pytest.fixture
def interrupted(tmp_path):
    """A DDPG checkpoint at step 60 of 100."""
    with pytest.raises(TrainingInterrupted):
        learn_resumable(pendulum(DDPG), 100, tmp_path, 50, SignalAt(60, signal.SIGINT))
    return tmp_path


def test_mismatched_algorithm_or_total(interrupted):
    with pytest.raises(ValueError, match=r"written by DDPG, but model_factory builds TD3.*delete"):
        learn_resumable(pendulum(TD3), 100, interrupted, 50)
    with pytest.raises(ValueError, match=r"total_timesteps=100, got 150: pass total_timesteps=100, or delete"):
        learn_resumable(pendulum(DDPG), 150, interrupted, 50)
    assert read_checkpoint(interrupted)["num_timesteps"] == 60  # type: ignore[index]


@pytest.mark.parametrize("missing", ["model.zip", "replay_buffer.pkl", "run_state.pkl"])
def test_checkpoint_with_missing_files_is_an_error(interrupted, missing):
    (interrupted / missing).unlink()
    with pytest.raises(FileNotFoundError, match=rf"lists \['{missing}'\], which is missing.*delete"):
        learn_resumable(pendulum(DDPG), 100, interrupted, 50)


def test_corrupt_run_state_is_an_error(interrupted):
    (interrupted / "run_state.pkl").write_bytes(b"not a pickle")
    with pytest.raises(ValueError, match=r"run_state\.pkl: not a run state .*delete"):
        learn_resumable(pendulum(DDPG), 100, interrupted, 50)


def test_inconsistent_or_corrupt_checkpoint_is_an_error(interrupted):
    path = interrupted / "checkpoint.json"
    state = json.loads(path.read_text())
    path.write_text(json.dumps({**state, "num_timesteps": 50}))
    with pytest.raises(ValueError, match=r"model\.zip is at step 60 but checkpoint\.json at step 50"):
        learn_resumable(pendulum(DDPG), 100, interrupted, 50)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        read_checkpoint(interrupted)
    path.write_text("{}")
    with pytest.raises(ValueError, match="not a learn_resumable checkpoint"):
        read_checkpoint(interrupted)


def test_signal_while_building_stops_before_training(tmp_path):
    def factory():
        os.kill(os.getpid(), signal.SIGINT)
        return pendulum(DDPG)()

    with pytest.raises(TrainingInterrupted, match="SIGINT at step 0 of 100"):
        learn_resumable(factory, 100, tmp_path, 50)
    assert read_checkpoint(tmp_path) is None


def test_handlers_restored_on_error_and_exception_pickles(tmp_path):
    previous = signal.getsignal(signal.SIGINT)

    def factory():
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        learn_resumable(factory, 100, tmp_path)
    assert signal.getsignal(signal.SIGINT) is previous
    error = pickle.loads(pickle.dumps(TrainingInterrupted(7, 10, tmp_path, signal.SIGTERM)))
    assert (error.num_timesteps, error.total_timesteps, error.checkpoint_dir, error.signum) == (7, 10, tmp_path, 15)
    assert "step 7 of 10" in str(error)


def test_read_checkpoint_of_empty_folder(tmp_path):
    assert read_checkpoint(tmp_path) is None and read_checkpoint(tmp_path / "nothing") is None


def course_ddpg(wrapper=None):
    """DDPG with Ornstein-Uhlenbeck noise (state carried from step to step) on Steps-v1 (MuJoCo, a per-episode layout)."""

    def make():
        env = gym.make("SkillTree/CheetahSteps-v1")
        env = env if wrapper is None else wrapper(env)
        noise = OrnsteinUhlenbeckActionNoise(np.zeros(6), np.full(6, 0.3))
        params = dict(learning_starts=50, buffer_size=1000, batch_size=16, policy_kwargs=dict(net_arch=[16]), seed=0)
        return DDPG("MlpPolicy", env, action_noise=noise, device="cpu", **params)

    return make


EXACT = {**FACTORIES, "ddpg-course-ou": course_ddpg()}


def _interrupted_and_resumed(factory, directory, total=300, at=120):
    with pytest.raises(TrainingInterrupted):
        learn_resumable(factory, total, directory, checkpoint_freq=1000, callback=SignalAt(at))
    return learn_resumable(factory, total, directory, checkpoint_freq=1000)


def _same_training(a, b, total=300):
    buffers = a.replay_buffer, b.replay_buffer
    same_data = all(
        np.array_equal(getattr(buffers[0], name)[:total], getattr(buffers[1], name)[:total])
        for name in ("observations", "actions", "rewards", "dones")
    )
    params = [th.nn.utils.parameters_to_vector(model.policy.parameters()) for model in (a, b)]
    return same_data and th.equal(*params)


@pytest.mark.parametrize("name", list(EXACT))
def test_resume_mid_episode_repeats_the_uninterrupted_run(tmp_path, name):
    # Step 120 is mid-episode for every factory (Pendulum's episodes are 200 steps, CartPole's and Steps-v1's
    # end when they end): the resumed run goes on with that episode, the same random streams (replay sampling,
    # noise, SAC's sampling, random actions before learning_starts) and the same simulator state.
    reference = learn_resumable(EXACT[name], 300, tmp_path / "reference", checkpoint_freq=1000)
    resumed = _interrupted_and_resumed(EXACT[name], tmp_path / "resumed")
    assert resumed.num_timesteps == reference.num_timesteps == 300
    assert _same_training(reference, resumed)


def test_without_the_env_state_the_resume_differs(tmp_path, monkeypatch):
    # The control of the test above: dropping the env state (the former behaviour) changes the run.
    reference = learn_resumable(EXACT["ddpg-course-ou"], 300, tmp_path / "reference", checkpoint_freq=1000)
    monkeypatch.setattr(checkpoint_module, "restore_env_state", lambda model, state: False)
    resumed = _interrupted_and_resumed(EXACT["ddpg-course-ou"], tmp_path / "resumed")
    assert not _same_training(reference, resumed)


class Unpicklable(gym.Wrapper):
    """A layer holding a lock (which does not pickle)."""

    def __init__(self, env):
        super().__init__(env)
        self.lock = threading.Lock()


class Extra(gym.Wrapper):
    """One more layer than the checkpoint's stack had."""


def test_env_that_does_not_pickle_resumes_from_a_fresh_episode(tmp_path):
    factory = course_ddpg(Unpicklable)
    resumed = _interrupted_and_resumed(factory, tmp_path)
    assert resumed.num_timesteps == 300
    buffer = resumed.replay_buffer
    # The interrupted episode was cut: step 120 starts from a reset, not from where step 119 ended.
    assert not np.array_equal(buffer.observations[120], buffer.next_observations[119])
    assert np.array_equal(buffer.observations[119], buffer.next_observations[118])


def test_other_env_stack_warns_and_resumes_from_a_fresh_episode(tmp_path):
    with pytest.raises(TrainingInterrupted):
        learn_resumable(course_ddpg(), 300, tmp_path, checkpoint_freq=1000, callback=SignalAt(120))
    with pytest.warns(UserWarning, match=r"env stack is .*Extra.*fresh episode with reseeded random streams"):
        resumed = learn_resumable(course_ddpg(Extra), 300, tmp_path, checkpoint_freq=1000)
    assert not np.array_equal(resumed.replay_buffer.observations[120], resumed.replay_buffer.next_observations[119])
