"""Whether a greedy policy clears boxes by its actions' size or their shape: the policy rescaled, on the box course.

    python benchmarks/greedy_action_probe.py runs/box/ddpg_box_buf/seed0/model.zip --algo DDPG
    python benchmarks/greedy_action_probe.py runs/box/naf_box_hbn_buf/seed0/model.zip
        [--before runs/box/naf_walk_hbn/seed0/model.zip] [--episodes 10] [--seed 10000] [--max-steps 1000]

The model acts greedily (NAF's mu, DDPG's actor) on CheetahBox-v0 with boxes of drawn heights and the skills'
training kwargs (a flip ends the episode, penalty 20), its action passed through each transform before the step:
``as is``, ``x0.7`` (no entry reaches a bound), ``x1.5 clipped`` and ``sign`` (every entry at a bound, bang-bang).
Per transform it prints the boxes cleared (``info["obstacles_cleared"]`` at the end), the flip rate and the return
over ``--episodes`` episodes (reset seeds ``--seed, --seed + 1, ...``, the same layouts for every transform), the
share of the stepped action's entries at the bounds (``|a| > 0.99``) and their mean ``|a|``. With ``--before``
(the model it was fine-tuned from, same algorithm) it also prints, on the states the model visits acting as is, how
far its greedy action moved from the earlier model's (mean ``|a - a_before|`` per entry) and both saturations.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_skilltree.experiments.settings import TRAIN_KWARGS
from sb3_skilltree.naf import NAF  # importing the package registers the courses

COURSE = "SkillTree/CheetahBox-v0"
COURSE_KWARGS: dict[str, Any] = {"box_height": None, **TRAIN_KWARGS}
ALGORITHMS: dict[str, type[OffPolicyAlgorithm]] = {"NAF": NAF, "DDPG": DDPG}
#: What is done to the greedy action (in the scaled space [-1, 1]) before it is stepped
TRANSFORMS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "as is": lambda action: action,
    "x0.7": lambda action: 0.7 * action,
    "x1.5 clipped": lambda action: np.clip(1.5 * action, -1.0, 1.0),
    "sign": np.sign,
}
SATURATED = 0.99


def greedy_action(model: OffPolicyAlgorithm, obs: np.ndarray) -> np.ndarray:
    """
    :param model: A NAF or DDPG model (in evaluation mode)
    :param obs: One observation
    :return: Its greedy action in the scaled space [-1, 1]: NAF's mu(x), DDPG's actor pi(x)
    """
    policy: Any = model.policy
    obs_tensor, _ = policy.obs_to_tensor(obs)
    with th.no_grad():
        action = policy.naf_net.mu_and_cholesky(obs_tensor)[0] if isinstance(model, NAF) else policy.actor(obs_tensor)
    return action[0].numpy()


def run_episodes(
    model: OffPolicyAlgorithm,
    env: gym.Env,
    transform: Callable[[np.ndarray], np.ndarray],
    episodes: int,
    seed: int,
    max_steps: int,
    before: OffPolicyAlgorithm | None = None,
) -> dict[str, float]:
    """
    :param model: A NAF or DDPG model
    :param env: The course
    :param transform: What is done to the greedy action before each step
    :param episodes: Number of episodes (reset seeds ``seed, seed + 1, ...``)
    :param seed: First reset seed
    :param max_steps: Most steps per episode
    :param before: An earlier model of the same algorithm, compared on the states visited (optional)
    :return: Means over the episodes of ``cleared``, ``flipped`` and ``return``; over the steps of ``saturated`` (the
        stepped action's entries at the bounds) and ``magnitude`` (its mean ``|a|``); with ``before``, ``shift`` (mean
        ``|a - a_before|``) and ``saturated_before`` (NaN without it)
    """
    for each in (model, before):
        if each is not None:
            each.policy.set_training_mode(False)
    cleared, flipped, returns = [], [], []
    saturated, magnitude, shift, saturated_before = [], [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        total = 0.0
        info: dict[str, Any] = {}
        for _ in range(max_steps):
            greedy = greedy_action(model, obs)
            action = transform(greedy)
            saturated.append(float(np.mean(np.abs(action) > SATURATED)))
            magnitude.append(float(np.mean(np.abs(action))))
            if before is not None:
                earlier = greedy_action(before, obs)
                shift.append(float(np.mean(np.abs(greedy - earlier))))
                saturated_before.append(float(np.mean(np.abs(earlier) > SATURATED)))
            obs, reward, terminated, truncated, info = env.step(model.policy.unscale_action(action))
            total += float(reward)
            if terminated or truncated:
                break
        cleared.append(float(info["obstacles_cleared"]))
        flipped.append(float(info["flipped"]))
        returns.append(total)
    nan = float("nan")
    return {
        "cleared": float(np.mean(cleared)),
        "flipped": float(np.mean(flipped)),
        "return": float(np.mean(returns)),
        "saturated": float(np.mean(saturated)),
        "magnitude": float(np.mean(magnitude)),
        "shift": float(np.mean(shift)) if shift else nan,
        "saturated_before": float(np.mean(saturated_before)) if saturated_before else nan,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="a saved NAF or DDPG model (model.zip)")
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default="NAF")
    parser.add_argument("--before", help="the model it was fine-tuned from (same algorithm)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=10_000)
    parser.add_argument("--max-steps", type=int, default=1000)
    args = parser.parse_args()
    if args.episodes < 1 or args.max_steps < 1:
        parser.error("--episodes and --max-steps must be >= 1")
    th.set_num_threads(1)
    algorithm = ALGORITHMS[args.algo]
    model = algorithm.load(args.model, device="cpu")
    before = algorithm.load(args.before, device="cpu") if args.before else None
    env = gym.make(COURSE, **COURSE_KWARGS)
    print(f"{COURSE} {COURSE_KWARGS}, {args.episodes} greedy episodes from seed {args.seed}")
    print(f"{'action':<13} {'cleared':>7} {'flipped':>7} {'return':>8} {'at bounds':>9} {'mean |a|':>8}")
    rows = {
        name: run_episodes(
            model, env, transform, args.episodes, args.seed, args.max_steps, before if name == "as is" else None
        )
        for name, transform in TRANSFORMS.items()
    }
    env.close()
    for name, row in rows.items():
        print(
            f"{name:<13} {row['cleared']:>7.2f} {row['flipped']:>7.2f} {row['return']:>8.1f} {row['saturated']:>9.2f} "
            f"{row['magnitude']:>8.2f}"
        )
    if before is not None:
        as_is = rows["as is"]
        print(
            f"against {args.before} on the states visited as is: mean |a - a_before| {as_is['shift']:.3f}, at bounds "
            f"{as_is['saturated_before']:.2f} before, {as_is['saturated']:.2f} after"
        )


if __name__ == "__main__":
    main()
