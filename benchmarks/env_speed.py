"""Steps/s of every SkillTree course vs HalfCheetah-v5, measured interleaved in one run and printed as ratios.

    python benchmarks/env_speed.py [--steps 2000] [--rounds 40]

Each round times a block of ``--steps`` steps of every env (``gymnasium.make``, so the same wrappers) on
the same pre-drawn random actions, resetting on episode end, in a freshly shuffled order. Time is this
process's CPU time, so other processes on a busy machine disturb it less. The ratio per course is the
median over rounds of (course steps/s) / (HalfCheetah-v5 steps/s in the same round), with its
interquartile range.

Courses run with ``terminate_when_flipped=False`` (and CheetahSteps-v1 also without success termination and with
1000-step episodes), so that every env has HalfCheetah-v5's episode structure; the extra row
``CheetahSteps-v1 (180-step episodes)`` is v1 as registered, apart from flips, to show the cost of its resets.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import sb3_skilltree
from sb3_skilltree.envs import COURSE_IDS
from sb3_skilltree.envs.courses import STEPS_V1_MAX_STEPS

REFERENCE = "HalfCheetah-v5"
STEPS_V1 = "SkillTree/CheetahSteps-v1"
#: Courses that end episodes on a flip would reset more often than HalfCheetah-v5 (and steps right after a reset,
#: cheetah in the air, are cheaper): compare the same episode structure.
SAME_EPISODES: dict[str, object] = {"terminate_when_flipped": False}
V1_SAME_EPISODES: dict[str, object] = {
    **SAME_EPISODES,
    "terminate_on_success": False,
    "max_steps": 1000,
    "max_episode_steps": 1000,
}


def benchmarked_envs() -> dict[str, tuple[str, dict[str, object]]]:
    """Row label -> (env ID, ``gymnasium.make`` kwargs)."""
    envs: dict[str, tuple[str, dict[str, object]]] = {REFERENCE: (REFERENCE, {})}
    for env_id in COURSE_IDS:
        envs[env_id] = (env_id, V1_SAME_EPISODES if env_id == STEPS_V1 else SAME_EPISODES)
    envs[f"{STEPS_V1} ({STEPS_V1_MAX_STEPS}-step episodes)"] = (STEPS_V1, SAME_EPISODES)
    return envs


def steps_per_second(env: gym.Env, actions: np.ndarray) -> float:
    start = time.process_time()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.process_time() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2_000, help="steps per env per round")
    parser.add_argument("--rounds", type=int, default=40, help="interleaved rounds")
    args = parser.parse_args()

    specs = benchmarked_envs()
    ids = list(specs)
    envs = {label: gym.make(env_id, **kwargs) for label, (env_id, kwargs) in specs.items()}  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(args.steps, 6)).astype(np.float32)
    for env in envs.values():
        env.reset(seed=0)
        steps_per_second(env, actions[:200])  # warm-up
    rates: dict[str, list[float]] = {env_id: [] for env_id in ids}
    for _ in range(args.rounds):
        for index in rng.permutation(len(ids)):
            rates[ids[index]].append(steps_per_second(envs[ids[index]], actions))
    print(f"sb3_skilltree {sb3_skilltree.__version__}: {args.rounds} interleaved rounds x {args.steps} steps per env")
    print(f"| env | steps/s (median) | ratio vs {REFERENCE} (median) | ratio IQR |")
    print("|---|---|---|---|")
    for env_id in ids:
        ratios = [rate / ref for rate, ref in zip(rates[env_id], rates[REFERENCE], strict=True)]
        q1, _, q3 = statistics.quantiles(ratios, n=4)
        print(f"| {env_id} | {statistics.median(rates[env_id]):,.0f} | {statistics.median(ratios):.3f} | {q1:.3f}-{q3:.3f} |")


if __name__ == "__main__":
    main()
