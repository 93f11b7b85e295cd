"""How a walker trained on flat ground reacts to a box in its terrain scan: the probe behind docs/naf.md's finding.

    python benchmarks/naf_scan_probe.py runs/box/naf_walk/seed0/model.zip [--algo NAF] [--episodes 8] [--noise 0.1]

The walker runs ``--episodes`` episodes of ``SkillTree/CheetahBox-v0`` (boxes of drawn heights, the shipped skills'
training kwargs), its deterministic action plus Gaussian noise of std ``--noise`` (the exploration it fine-tunes with),
under three conditions on the same episode seeds:

- ``as trained``: the model as saved;
- ``scan zeroed``: the terrain-scan entries of every observation set to 0, as they were on the flat course;
- ``scan variance 1``: for a model whose first layer is a batch norm, that layer's running variance on the scan
  entries set to 1 (it is 0 after flat ground, where the scan never changes), so a 0.3 m box reads as 0.3, not
  0.3 / sqrt(eps) ~ 95.

Per condition it prints the share of boxes cleared, the share of flips, and each episode's furthest x (m). It also
prints the first layer's running variance on the scan entries.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_skilltree.experiments.settings import TRAIN_KWARGS
from sb3_skilltree.naf import NAF  # importing the package registers the courses

COURSE = "SkillTree/CheetahBox-v0"
COURSE_KWARGS: dict[str, Any] = {"box_height": None, **TRAIN_KWARGS}
#: HalfCheetah-v5's observation size: the terrain scan follows it
SCAN_START = 17
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"NAF": NAF, "DDPG": DDPG}


def input_batch_norm(model: BaseAlgorithm) -> th.nn.BatchNorm1d | None:
    """
    :param model: A NAF or DDPG model
    :return: The NAF network's input batch norm, if its trunk starts with one
    """
    net = getattr(model.policy, "naf_net", None)
    first = net.trunk[0] if net is not None and len(net.trunk) > 0 else None
    return first if isinstance(first, th.nn.BatchNorm1d) and first.running_var is not None else None


def probe(
    model: BaseAlgorithm, episodes: int, noise: float, seed: int, transform: Callable[[np.ndarray], np.ndarray]
) -> tuple[float, float, list[float]]:
    """
    :param model: The walker
    :param episodes: Number of episodes
    :param noise: Std of the Gaussian noise added to the deterministic action (clipped to the bounds)
    :param seed: Seed of the first episode (the others follow) and of the noise
    :param transform: Applied to each observation before the model sees it
    :return: Share of boxes cleared, share of episodes that flipped, furthest x of each episode
    """
    env = gym.make(COURSE, **COURSE_KWARGS)
    rng = np.random.default_rng(seed)
    cleared, flipped, furthest = [], [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        x_max = info.get("x_position", 0.0)
        done = False
        while not done:
            action, _ = model.predict(transform(obs), deterministic=True)
            action = np.clip(action + noise * rng.standard_normal(action.shape), -1.0, 1.0)
            obs, _, terminated, truncated, info = env.step(action)
            x_max = max(x_max, info["x_position"])
            done = terminated or truncated
        cleared.append(info["obstacles_cleared"])
        flipped.append(float(info["flipped"]))
        furthest.append(round(float(x_max), 1))
    env.close()
    return float(np.mean(cleared)), float(np.mean(flipped)), furthest


def scan_zeroed(obs: np.ndarray) -> np.ndarray:
    blind = obs.copy()
    blind[SCAN_START:] = 0.0
    return blind


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="a saved walker (model.zip)")
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default="NAF")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--noise", type=float, default=0.1)
    parser.add_argument("--seed", type=int, default=200)
    args = parser.parse_args()
    if args.episodes < 1 or args.noise < 0:
        parser.error("--episodes must be >= 1 and --noise >= 0")
    th.set_num_threads(1)
    model = ALGORITHMS[args.algo].load(args.model, device="cpu")
    norm = input_batch_norm(model)
    variance = norm.running_var if norm is not None else None
    if variance is not None:
        print("input batch norm running variance on the scan:", np.round(variance[SCAN_START:].numpy(), 4).tolist())
    conditions: list[tuple[str, Callable[[np.ndarray], np.ndarray]]] = [
        ("as trained", lambda o: o),
        ("scan zeroed", scan_zeroed),
    ]
    print(f"{COURSE} {COURSE_KWARGS}, {args.episodes} episodes from seed {args.seed}, noise std {args.noise}")
    print(f"{'condition':<16} {'cleared':>7} {'flipped':>7}  furthest x (m)")
    for name, transform in conditions:
        cleared, flipped, furthest = probe(model, args.episodes, args.noise, args.seed, transform)
        print(f"{name:<16} {cleared:>7.2f} {flipped:>7.2f}  {furthest}")
    if variance is not None:
        with th.no_grad():
            variance[SCAN_START:] = 1.0
        cleared, flipped, furthest = probe(model, args.episodes, args.noise, args.seed, lambda o: o)
        print(f"{'scan variance 1':<16} {cleared:>7.2f} {flipped:>7.2f}  {furthest}")


if __name__ == "__main__":
    main()
