"""How well a NAF model's value knows the states it visits: V(x) against the discounted return that follows.

    python benchmarks/naf_value_probe.py runs/box/naf_box_hbn_buf/seed0/model.zip [--course SkillTree/CheetahBox-v0]
        [--episodes 4] [--reward-scale 0.1] [--seed 10000] [--max-steps 1000]
    python benchmarks/naf_value_probe.py runs/box/ddpg_box_buf/seed0/model.zip --algo DDPG --reward-scale 1

The model acts greedily (mu; a DDPG model its actor, whose V is its critic's Q(x, pi(x)), without P) for
``--episodes`` episodes of the course with the skills' training kwargs (episodes end on a flip, penalty 20; boxes of
drawn heights on the box course). At every step it records V(x), the share of the greedy action's entries at the
bounds (``|mu| > 0.99``), the smallest and largest eigenvalue of P(x) = L L^T (the advantage's curvature) and the
torso's x; the discounted return G_t = sum_k gamma^k r_(t+k) uses the model's gamma and the reward as the learner saw
it: times ``--reward-scale``, the zoo entry's ``ScaleReward`` (0.1 for NAF's walk entry, 1 without one). Episodes
are cut at ``--max-steps``, so G of the last steps lacks what a longer episode would add.

Per window of steps it prints the mean V, the mean G, their difference, mu's saturation, the medians of P's smallest
and largest eigenvalue and the mean x.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_skilltree.experiments.settings import TRAIN_KWARGS
from sb3_skilltree.naf import NAF  # importing the package registers the courses

DRAWN_BOXES: dict[str, Any] = {"box_height": None}
ALGORITHMS: dict[str, type[OffPolicyAlgorithm]] = {"NAF": NAF, "DDPG": DDPG}
WINDOWS = ((0, 50), (50, 150), (150, 300), (300, 1000))


def discounted_returns(rewards: Sequence[float], gamma: float) -> list[float]:
    """
    :param rewards: One episode's rewards
    :param gamma: Discount factor
    :return: G_t for every step t (0 after the last step)
    """
    value, returns = 0.0, []
    for reward in reversed(rewards):
        value = reward + gamma * value
        returns.append(value)
    return returns[::-1]


def greedy_value(model: OffPolicyAlgorithm, obs: th.Tensor) -> tuple[th.Tensor, float, tuple[float, float]]:
    """
    :param model: A NAF model, or a DDPG one (its critic's Q(x, pi(x)) as V; no P)
    :param obs: One observation, as a batch of one
    :return: The greedy action in [-1, 1], V(x), and P(x)'s smallest and largest eigenvalue (NaN for DDPG)
    """
    if isinstance(model, NAF):
        mu, chol = model.policy.naf_net.mu_and_cholesky(obs)
        eigenvalues = th.linalg.eigvalsh(chol @ chol.transpose(1, 2))[0]
        return mu, float(model.policy.naf_net.value(obs)), (float(eigenvalues[0]), float(eigenvalues[-1]))
    policy: Any = model.policy
    action = policy.actor(obs)
    return action, float(policy.critic.q1_forward(obs, action)), (float("nan"), float("nan"))


def value_trace(
    model: OffPolicyAlgorithm, env: gym.Env, episodes: int, seed: int, reward_scale: float, max_steps: int
) -> np.ndarray:
    """
    :param model: A NAF or DDPG model
    :param env: The course
    :param episodes: Number of episodes (reset seeds ``seed, seed + 1, ...``)
    :param seed: First reset seed
    :param reward_scale: Factor on the course's reward, as the learner saw it
    :param max_steps: Most steps per episode
    :return: One row per step: step, V, G, mu's saturated share, P's smallest and largest eigenvalue, x
    """
    model.policy.set_training_mode(False)
    rows: list[list[float]] = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        steps, rewards = [], []
        for step in range(max_steps):
            with th.no_grad():
                obs_tensor, _ = model.policy.obs_to_tensor(obs)
                mu, value, eigenvalues = greedy_value(model, obs_tensor)  # type: ignore[arg-type]
            saturated = float((mu.abs() > 0.99).float().mean())
            steps.append([step, value, saturated, *eigenvalues])
            obs, reward, terminated, truncated, info = env.step(model.policy.unscale_action(mu[0].numpy()))
            steps[-1].append(float(info["x_position"]))
            rewards.append(reward_scale * float(reward))
            if terminated or truncated:
                break
        for row, ret in zip(steps, discounted_returns(rewards, model.gamma), strict=True):
            rows.append([row[0], row[1], ret, *row[2:]])
    return np.array(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="a saved NAF model (model.zip)")
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default="NAF")
    parser.add_argument("--course", default="SkillTree/CheetahBox-v0")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--reward-scale", type=float, default=0.1)
    parser.add_argument("--seed", type=int, default=10_000)
    parser.add_argument("--max-steps", type=int, default=1000)
    args = parser.parse_args()
    if args.episodes < 1 or args.max_steps < 1 or args.reward_scale <= 0:
        parser.error("--episodes and --max-steps must be >= 1, --reward-scale > 0")
    th.set_num_threads(1)
    model = ALGORITHMS[args.algo].load(args.model, device="cpu")
    kwargs = {**(DRAWN_BOXES if args.course == "SkillTree/CheetahBox-v0" else {}), **TRAIN_KWARGS}
    env = gym.make(args.course, **kwargs)
    rows = value_trace(model, env, args.episodes, args.seed, args.reward_scale, args.max_steps)
    env.close()
    print(
        f"{args.course} {kwargs}, {args.episodes} greedy episodes from seed {args.seed}, gamma {model.gamma}, "
        f"reward x {args.reward_scale}"
    )
    print(f"{'steps':<10} {'V':>7} {'G':>7} {'V - G':>7} {'mu sat':>6} {'P eig min':>10} {'P eig max':>10} {'x (m)':>6}")
    for low, high in WINDOWS:
        window = rows[(rows[:, 0] >= low) & (rows[:, 0] < high)]
        if len(window) == 0:
            continue
        value, ret = window[:, 1].mean(), window[:, 2].mean()
        print(
            f"{f'{low}-{high}':<10} {value:>7.2f} {ret:>7.2f} {value - ret:>7.2f} {window[:, 3].mean():>6.2f} "
            f"{np.median(window[:, 4]):>10.2e} {np.median(window[:, 5]):>10.2e} {window[:, 6].mean():>6.2f}"
        )


if __name__ == "__main__":
    main()
