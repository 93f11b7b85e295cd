"""GatherReplayBuffer samples what SB3's ReplayBuffer samples, draw for draw, and NAF uses it by default."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_skilltree.common.buffers import GatherReplayBuffer, append_transitions
from sb3_skilltree.naf import NAF
from tests.test_naf_run import DictPointEnv

OBS_SPACE = spaces.Box(-np.inf, np.inf, (5,), np.float64)
ACTION_SPACE = spaces.Box(-1.0, 1.0, (2,), np.float32)


def filled_pair(
    n_envs: int, optimize_memory_usage: bool, n_added: int, buffer_size: int = 40
) -> tuple[ReplayBuffer, GatherReplayBuffer]:
    """SB3's buffer and the gathering one, given the same transitions (some of them ended by timeouts)."""
    kwargs = dict(n_envs=n_envs, optimize_memory_usage=optimize_memory_usage, handle_timeout_termination=True)
    if optimize_memory_usage:
        kwargs["handle_timeout_termination"] = False  # SB3 refuses the two together
    buffers = (
        ReplayBuffer(buffer_size, OBS_SPACE, ACTION_SPACE, **kwargs),
        GatherReplayBuffer(buffer_size, OBS_SPACE, ACTION_SPACE, **kwargs),
    )
    rng = np.random.default_rng(0)
    for _ in range(n_added):
        obs, next_obs = rng.standard_normal((2, n_envs, 5))
        action = rng.uniform(-1, 1, (n_envs, 2)).astype(np.float32)
        reward, done = rng.standard_normal(n_envs), rng.random(n_envs) < 0.3
        infos = [{"TimeLimit.truncated": bool(flag)} for flag in rng.random(n_envs) < 0.5]
        for buffer in buffers:
            buffer.add(obs, next_obs, action, reward, done, infos)
    return buffers


def assert_same_samples(reference, gathered) -> None:
    for name in ("observations", "actions", "next_observations", "dones", "rewards"):
        expected, got = getattr(reference, name), getattr(gathered, name)
        assert got.dtype == expected.dtype and got.shape == expected.shape, name
        assert th.equal(got, expected), name


@pytest.mark.parametrize("n_envs", [1, 3])
@pytest.mark.parametrize("optimize_memory_usage", [False, True])
@pytest.mark.parametrize("n_added", [25, 97])  # partly filled, and wrapped around
def test_samples_are_sb3s_bit_for_bit(n_envs: int, optimize_memory_usage: bool, n_added: int) -> None:
    reference, gathered = filled_pair(n_envs, optimize_memory_usage, n_added)
    for seed in range(5):
        np.random.seed(seed)
        expected, next_draw = reference.sample(16), np.random.randint(1 << 30)
        np.random.seed(seed)
        assert_same_samples(expected, gathered.sample(16))
        assert np.random.randint(1 << 30) == next_draw  # it drew the same random numbers


def test_timeouts_are_not_terminations() -> None:
    _, gathered = filled_pair(1, False, 30)
    np.random.seed(0)
    sample = gathered.sample(256)
    rows = np.random.RandomState(0).randint(0, 30, size=256)
    expected = gathered.dones[rows, 0] * (1 - gathered.timeouts[rows, 0])
    assert np.array_equal(sample.dones.numpy().ravel(), expected)
    assert 0 < expected.sum() < gathered.dones[rows, 0].sum()  # some dones were timeouts


def normalizing_venv() -> VecNormalize:
    """A VecNormalize with set, non-trivial statistics for OBS_SPACE's observations and the rewards."""
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")] * 2))
    venv.obs_rms.mean, venv.obs_rms.var = np.arange(5.0), np.arange(1.0, 6.0)
    venv.ret_rms.var = np.array(4.0)
    venv.observation_space = OBS_SPACE
    return venv


def test_samples_are_normalised_like_sb3s() -> None:
    reference, gathered = filled_pair(2, False, 30)
    venv = normalizing_venv()
    np.random.seed(1)
    expected = reference.sample(8, env=venv)
    np.random.seed(1)
    assert_same_samples(expected, gathered.sample(8, env=venv))
    assert not th.equal(expected.rewards, th.from_numpy(reference.rewards[:8, :1]))  # it did normalise


@pytest.mark.parametrize("n_envs", [1, 3])
@pytest.mark.parametrize("optimize_memory_usage", [False, True])
@pytest.mark.parametrize("n_added", [25, 97])
@pytest.mark.parametrize("chunk", [1, 3, 32])
def test_sample_batches_are_sb3s_minibatches_in_order(
    n_envs: int, optimize_memory_usage: bool, n_added: int, chunk: int
) -> None:
    reference, gathered = filled_pair(n_envs, optimize_memory_usage, n_added)
    np.random.seed(3)
    expected = [reference.sample(16) for _ in range(7)]
    next_draw = np.random.randint(1 << 30)
    np.random.seed(3)
    batches = list(gathered.sample_batches(7, 16, chunk=chunk))
    assert len(batches) == 7 and np.random.randint(1 << 30) == next_draw  # the same draws, no more
    for want, got in zip(expected, batches, strict=True):
        assert_same_samples(want, got)
        assert got.discounts is None and got.observations.is_contiguous()


def test_sample_batches_normalise_as_sample_does() -> None:
    reference, gathered = filled_pair(2, False, 30)
    venv = normalizing_venv()
    np.random.seed(2)
    expected = [reference.sample(8, env=venv) for _ in range(3)]
    np.random.seed(2)
    for want, got in zip(expected, gathered.sample_batches(3, 8, env=venv), strict=True):
        assert_same_samples(want, got)


def test_samples_do_not_alias_the_storage() -> None:
    _, gathered = filled_pair(1, False, 30)
    sample = gathered.sample(4)
    before = gathered.observations.copy()
    sample.observations.add_(1.0)
    sample.rewards.add_(1.0)
    assert np.array_equal(gathered.observations, before)


def test_naf_samples_with_it_by_default_and_keeps_sb3s_buffer_otherwise() -> None:
    assert type(NAF("MlpPolicy", "Pendulum-v1").replay_buffer) is GatherReplayBuffer
    assert type(NAF("MlpPolicy", "Pendulum-v1", replay_buffer_class=ReplayBuffer).replay_buffer) is ReplayBuffer
    assert type(NAF("MlpPolicy", "Pendulum-v1", n_steps=3).replay_buffer) is NStepReplayBuffer
    assert type(NAF("MultiInputPolicy", DictPointEnv()).replay_buffer) is DictReplayBuffer


def test_naf_trains_exactly_as_with_sb3s_buffer() -> None:
    kwargs = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[16]), seed=0)
    weights = []
    for buffer_class in (ReplayBuffer, None):
        model = NAF("MlpPolicy", "Pendulum-v1", replay_buffer_class=buffer_class, **kwargs).learn(400)
        weights.append([param.detach().clone() for param in model.policy.parameters()])
    assert all(th.equal(a, b) for a, b in zip(*weights, strict=True))


def test_naf_trains_exactly_as_with_sb3s_buffer_with_many_updates_a_call() -> None:
    # train() takes a call's minibatches from sample_batches: the same weights as from SB3's sample, call by call
    kwargs = dict(learning_starts=100, batch_size=32, gradient_steps=5, policy_kwargs=dict(net_arch=[16]), seed=0)
    weights = []
    for buffer_class in (ReplayBuffer, None):
        model = NAF("MlpPolicy", "Pendulum-v1", replay_buffer_class=buffer_class, **kwargs).learn(300)
        weights.append([param.detach().clone() for param in model.policy.parameters()])
    assert all(th.equal(a, b) for a, b in zip(*weights, strict=True))


class CountingBuffer(GatherReplayBuffer):
    """A subclass with its own ``sample``: train() must call it, not the batched path."""

    calls = 0

    def sample(self, batch_size, env=None):
        CountingBuffer.calls += 1
        return super().sample(batch_size, env)


def test_naf_keeps_a_replaced_sample() -> None:
    model = NAF("MlpPolicy", "Pendulum-v1", replay_buffer_class=CountingBuffer, learning_starts=50, gradient_steps=3)
    model.learn(60)
    assert CountingBuffer.calls == 3 * 10  # every update of the 10 training steps (after the 50 random ones)
    model.replay_buffer.sample_batches = None  # type: ignore[assignment, union-attr]  # would fail if used
    model.train(gradient_steps=2, batch_size=8)
    assert CountingBuffer.calls == 3 * 10 + 2


def transitions(buffer: ReplayBuffer) -> dict[str, np.ndarray]:
    """A non-memory-saving buffer's transitions, oldest first."""
    order = np.roll(np.arange(buffer.buffer_size), -buffer.pos) if buffer.full else np.arange(buffer.pos)
    fields = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
    return {name: getattr(buffer, name)[order] for name in fields}


@pytest.mark.parametrize("n_added", [25, 97])  # partly filled, and wrapped around (oldest at pos)
@pytest.mark.parametrize("n_envs", [1, 3])
def test_append_transitions_puts_the_source_oldest_first_after_the_targets(n_added: int, n_envs: int) -> None:
    source, _ = filled_pair(n_envs, False, n_added)
    target, _ = filled_pair(n_envs, False, 7, buffer_size=60 * n_envs)  # SB3 holds buffer_size // n_envs rows
    before = transitions(target)
    append_transitions(target, source)
    after, expected = transitions(target), transitions(source)
    count = min(n_added, 40 // n_envs)
    assert target.pos == 7 + count and not target.full and target.size() == 7 + count
    for name, values in after.items():
        seams = slice(None) if name not in ("dones", "timeouts") else slice(None, -1)  # checked below
        assert np.array_equal(values[:7][seams], before[name][seams]), name
        assert np.array_equal(values[7:][seams], expected[name][seams]), name
    # Where the two runs' transitions meet, an episode that had not ended is cut as by a time limit
    for ours, theirs in ((after, before), (after, expected)):
        row, old = (6, 6) if theirs is before else (-1, -1)
        was_done = theirs["dones"][old] == 1
        assert np.all(ours["dones"][row] == 1)
        assert np.array_equal(ours["timeouts"][row], np.where(was_done, theirs["timeouts"][old], 1.0))
    # What the source added last is the target's newest transition
    assert np.array_equal(target.observations[target.pos - 1], source.observations[(source.pos - 1) % source.buffer_size])


def test_append_transitions_filling_the_target_wraps_it() -> None:
    source, _ = filled_pair(1, False, 25)
    target = ReplayBuffer(25, OBS_SPACE, ACTION_SPACE, handle_timeout_termination=True)
    append_transitions(target, source)
    assert target.full and target.pos == 0 and np.array_equal(transitions(target)["rewards"], transitions(source)["rewards"])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda s: ReplayBuffer(30, OBS_SPACE, ACTION_SPACE), r"room for 30 transitions, the source holds 40"),
        (lambda s: ReplayBuffer(90, OBS_SPACE, spaces.Box(-1, 1, (3,), np.float32)), r"source buffer's action_space"),
        (
            lambda s: ReplayBuffer(90, OBS_SPACE, ACTION_SPACE, n_envs=2),
            r"source buffer's n_envs 1 differs from the target's 2",
        ),
        (
            lambda s: ReplayBuffer(90, OBS_SPACE, ACTION_SPACE, optimize_memory_usage=True, handle_timeout_termination=False),
            r"optimize_memory_usage False differs from the target's True",
        ),
    ],
)
def test_append_transitions_refuses_what_does_not_fit(make, match) -> None:
    source, _ = filled_pair(1, False, 50)
    target = make(source)
    with pytest.raises(ValueError, match=match):
        append_transitions(target, source)
    assert target.pos == 0 and not target.full  # nothing written


def test_append_transitions_refuses_other_buffers() -> None:
    source, _ = filled_pair(1, True, 10)
    with pytest.raises(ValueError, match=r"optimize_memory_usage=True .* not supported"):
        append_transitions(
            ReplayBuffer(90, OBS_SPACE, ACTION_SPACE, optimize_memory_usage=True, handle_timeout_termination=False), source
        )
    with pytest.raises(TypeError, match=r"source must be an SB3 ReplayBuffer \(not a DictReplayBuffer\), got dict"):
        append_transitions(ReplayBuffer(90, OBS_SPACE, ACTION_SPACE), {})  # type: ignore[arg-type]
    dict_space = spaces.Dict({"x": OBS_SPACE})
    with pytest.raises(
        TypeError, match=r"target must be an SB3 ReplayBuffer \(not a DictReplayBuffer\), got DictReplayBuffer"
    ):
        append_transitions(DictReplayBuffer(90, dict_space, ACTION_SPACE), source)


def test_sample_batches_refuses_bad_counts_when_called() -> None:
    _, gathered = filled_pair(1, False, 30)
    with pytest.raises(ValueError, match=r"chunk must be an integer >= 1, got 0"):
        gathered.sample_batches(4, 8, chunk=0)
    with pytest.raises(TypeError, match=r"batch_size must be an integer >= 1, got float"):
        gathered.sample_batches(4, 8.0)
    assert list(gathered.sample_batches(0, 8)) == []
