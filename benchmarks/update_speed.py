"""Gradient updates per second of NAF vs SB3 DDPG, same width and batch, interleaved in one process.

Both models get a replay buffer filled with random transitions of the HalfCheetah-v5 shapes (obs 17, action 6)
and then run ``model.train(gradient_steps=block, batch_size=batch)`` in alternating blocks over several rounds,
so that machine noise (turbo, other processes) hits both algorithms alike. The reported figure is the ratio of
the median updates/s.

Example::

    python benchmarks/update_speed.py --rounds 5 --block 200 --threads 1
    python benchmarks/update_speed.py --rounds 5 --block 200 --threads 1 --breakdown  # and where NAF's time goes
    python benchmarks/update_speed.py --rounds 5 --block 200 --threads 1 --ddpg-gather  # DDPG on NAF's buffer too
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DDPG
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger

from sb3_skilltree.common.buffers import GatherReplayBuffer
from sb3_skilltree.naf import NAF


class ShapeEnv(gym.Env):
    """
    A do-nothing env with HalfCheetah-v5's spaces (so the benchmark does not need MuJoCo to step).

    :param obs_dim: Observation size
    :param action_dim: Action size
    """

    def __init__(self, obs_dim: int = 17, action_dim: int = 6):
        self.observation_space = spaces.Box(-np.inf, np.inf, (obs_dim,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (action_dim,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.zeros(self.observation_space.shape), 0.0, False, False, {}


def fill_buffer(model: BaseAlgorithm, n: int, rng: np.random.Generator) -> None:
    """
    Fill the model's replay buffer with ``n`` random transitions.

    :param model: An off-policy model
    :param n: Number of transitions
    :param rng: Random generator
    """
    buf = model.replay_buffer  # type: ignore[attr-defined]
    obs_shape, act_dim = buf.observations.shape[2:], buf.actions.shape[2]
    buf.observations[:n] = rng.standard_normal((n, 1, *obs_shape))
    buf.next_observations[:n] = rng.standard_normal((n, 1, *obs_shape))
    buf.actions[:n] = rng.uniform(-1, 1, (n, 1, act_dim))
    buf.rewards[:n] = rng.standard_normal((n, 1))
    buf.dones[:n] = rng.random((n, 1)) < 0.01
    buf.pos = n


def make_models(args: argparse.Namespace) -> dict[str, BaseAlgorithm]:
    """
    :param args: Parsed command line
    :return: The models by name, with filled replay buffers and a silent logger
    """
    net_kwargs = dict(net_arch=list(args.net_arch))
    # NAF's default optimizer is fused Adam; --ddpg-fused gives DDPG the same, to separate that gain from the rest
    ddpg_kwargs = dict(net_kwargs, optimizer_kwargs=dict(fused=True)) if args.ddpg_fused else dict(net_kwargs)
    common = dict(buffer_size=args.buffer, batch_size=args.batch, learning_starts=0, seed=0, device="cpu")
    # NAF's default buffer is GatherReplayBuffer; --ddpg-gather gives DDPG the same, to separate that gain too
    ddpg_buffer = dict(replay_buffer_class=GatherReplayBuffer) if args.ddpg_gather else {}
    models: dict[str, BaseAlgorithm] = {
        "NAF": NAF("MlpPolicy", ShapeEnv(), policy_kwargs=dict(net_kwargs, share_trunk=True), **common),
        "NAF-separate": NAF("MlpPolicy", ShapeEnv(), policy_kwargs=dict(net_kwargs, share_trunk=False), **common),
        "DDPG": DDPG("MlpPolicy", ShapeEnv(), policy_kwargs=ddpg_kwargs, **ddpg_buffer, **common),
    }
    rng = np.random.default_rng(0)
    for model in models.values():
        fill_buffer(model, args.buffer, rng)
        model.set_logger(Logger(folder=None, output_formats=[]))
        model.train(gradient_steps=20, batch_size=args.batch)  # warm-up (allocator, autograd caches)
    return models


_MISSING = object()


class SegmentTimer:
    """
    Wall-clock time of the parts of NAF's ``train()``, measured inside the real loop: the minibatch sampling, the online
    network's forward pass (V, mu, L and Q), the target pass (V' only), the backward pass and the optimizer step are
    timed by wrapping the calls ``train()`` makes; the rest (loss, finite check, target update, statistics, the Python
    loop) is what remains of the total.

    :param model: A NAF model with a filled replay buffer
    """

    PARTS = ("sampling", "online forward", "target pass", "backward", "optimizer step")

    def __init__(self, model: NAF):
        self.model = model
        self.seconds = dict.fromkeys(self.PARTS, 0.0)

    def _timed(self, part: str, func: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            result = func(*args, **kwargs)
            self.seconds[part] += time.perf_counter() - start
            return result

        return timed

    def _timed_batches(self, func: Callable[..., Any]) -> Callable[..., Any]:
        """``sample_batches`` with each minibatch's ``next`` timed as sampling (its draws and gathers happen there)."""

        def timed(*args: Any, **kwargs: Any) -> Any:
            batches = func(*args, **kwargs)
            while True:
                start = time.perf_counter()
                try:
                    batch = next(batches)
                except StopIteration:
                    return
                finally:
                    self.seconds["sampling"] += time.perf_counter() - start
                yield batch

        return timed

    def run(self, gradient_steps: int, batch_size: int) -> dict[str, float]:
        """
        :param gradient_steps: Updates to time
        :param batch_size: Minibatch size
        :return: Microseconds per update of each part, with "rest" and "total"
        """
        model, policy = self.model, self.model.policy
        backward = th.Tensor.backward
        patched = [
            (model.replay_buffer, "sample", "sampling"),
            (policy.naf_net, "evaluate", "online forward"),
            (policy.naf_net_target, "value", "target pass"),
            (policy.optimizer, "step", "optimizer step"),
        ]
        # What the instances held under those names before (usually nothing: the class's method), to put back
        before = [vars(obj).get(name, _MISSING) for obj, name, _ in patched]
        try:
            for obj, name, part in patched:
                setattr(obj, name, self._timed(part, getattr(obj, name)))
            if hasattr(model.replay_buffer, "sample_batches"):  # NAF's default buffer hands out a call's minibatches
                before.append(vars(model.replay_buffer).get("sample_batches", _MISSING))
                patched.append((model.replay_buffer, "sample_batches", "sampling"))
                model.replay_buffer.sample_batches = self._timed_batches(model.replay_buffer.sample_batches)
            th.Tensor.backward = self._timed("backward", backward)  # type: ignore[method-assign]
            start = time.perf_counter()
            model.train(gradient_steps=gradient_steps, batch_size=batch_size)
            total = time.perf_counter() - start
        finally:
            th.Tensor.backward = backward  # type: ignore[method-assign]
            for (obj, name, _), value in zip(patched, before, strict=True):
                if value is _MISSING:
                    vars(obj).pop(name, None)
                else:
                    setattr(obj, name, value)
        parts = {part: seconds / gradient_steps * 1e6 for part, seconds in self.seconds.items()}
        parts["rest"] = total / gradient_steps * 1e6 - sum(parts.values())
        parts["total"] = total / gradient_steps * 1e6
        return parts


def print_breakdown(model: NAF, args: argparse.Namespace) -> None:
    """
    Print where NAF's update time goes (median over ``--rounds`` of ``--block`` updates).

    :param model: The NAF model
    :param args: Parsed command line
    """
    runs = [SegmentTimer(model).run(args.block, args.batch) for _ in range(args.rounds)]
    total = statistics.median(run["total"] for run in runs)
    print(f"\nNAF update, where the time goes (median of {args.rounds} x {args.block} updates, us per update;")
    print("each part's median on its own, so the shares need not add up to 100 %):")
    for part in (*SegmentTimer.PARTS, "rest", "total"):
        value = statistics.median(run[part] for run in runs)
        print(f"{part:>15}: {value:7.1f} us  {100 * value / total:5.1f} %")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=5, help="Number of interleaved rounds")
    parser.add_argument("--block", type=int, default=200, help="Gradient steps per model per round")
    parser.add_argument("--batch", type=int, default=256, help="Minibatch size")
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256], help="Hidden widths (both algorithms)")
    parser.add_argument("--buffer", type=int, default=10_000, help="Random transitions in each replay buffer")
    parser.add_argument("--ddpg-fused", action="store_true", help="Give DDPG fused Adam too (NAF's default)")
    parser.add_argument("--ddpg-gather", action="store_true", help="Give DDPG GatherReplayBuffer too (NAF's default)")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    parser.add_argument("--breakdown", action="store_true", help="Also time the parts of NAF's update")
    args = parser.parse_args()
    th.set_num_threads(args.threads)

    models = make_models(args)
    rates: dict[str, list[float]] = {name: [] for name in models}
    for round_idx in range(args.rounds):
        # Alternate the order each round so neither algorithm always runs first
        names = list(models) if round_idx % 2 == 0 else list(reversed(models))
        for name in names:
            start = time.perf_counter()
            models[name].train(gradient_steps=args.block, batch_size=args.batch)  # type: ignore[attr-defined]
            rates[name].append(args.block / (time.perf_counter() - start))
        print(f"round {round_idx + 1}: " + ", ".join(f"{n} {rates[n][-1]:.0f} upd/s" for n in models))

    medians = {name: statistics.median(r) for name, r in rates.items()}
    print(
        f"\nnet_arch={args.net_arch} batch={args.batch} threads={args.threads} rounds={args.rounds} block={args.block} "
        f"ddpg_fused={args.ddpg_fused} ddpg_gather={args.ddpg_gather}"
    )
    for name, med in medians.items():
        print(f"{name:>13}: median {med:8.1f} updates/s  (min {min(rates[name]):.1f}, max {max(rates[name]):.1f})")
    for name in ("NAF", "NAF-separate"):
        print(f"ratio {name} / DDPG: {medians[name] / medians['DDPG']:.2f}x")
    if args.breakdown:
        print_breakdown(models["NAF"], args)  # type: ignore[arg-type]


if __name__ == "__main__":
    main()
