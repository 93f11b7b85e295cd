"""What a fresh replay buffer does to a batch-normalised NAF walker: fine-tuned with its batch norm updating or frozen.

    python benchmarks/naf_fine_tune_probe.py runs/box/naf_walk_hbn/seed0/model.zip [--course SkillTree/CheetahWalk-v0]
        [--steps 5000] [--learning-starts 1000] [--learning-rate LR] [--episodes 3] [--eval-course ID]

The walker is loaded with a new, empty replay buffer (as the ``box`` experiment's fine-tuning arms start), trained for
``--steps`` steps on ``--course`` (boxes of drawn heights for ``SkillTree/CheetahBox-v0``; the shipped skills'
training kwargs; rewards scaled by 0.1 as NAF's walker entry trains; ``--learning-rate``, by default the walker's),
the first ``--learning-starts`` of them random actions, then evaluated deterministically for ``--episodes`` episodes
(unscaled return and final x) on ``--eval-course`` (by default the course it fine-tuned on). Two arms from one seed:

- ``batch norm updating``: as NAF trains, the batch norm layers normalise each minibatch by its own statistics and
  track them, so the new buffer's states (random actions near the start) re-scale every hidden layer;
- ``batch norm frozen``: the batch norm layers stay in evaluation mode during the updates, normalising with the
  walker's running statistics (the weights still train).

A third line evaluates the walker before any update.
"""

from __future__ import annotations

import argparse
from typing import Any

import gymnasium as gym
import torch as th

from sb3_skilltree.experiments.settings import TRAIN_KWARGS
from sb3_skilltree.naf import NAF  # importing the package registers the courses
from sb3_skilltree.wrappers import ScaleReward

DRAWN_BOXES: dict[str, Any] = {"box_height": None}
#: Episode seeds of the evaluation (far from the training env's)
EVAL_SEED = 100


def course_kwargs(course: str) -> dict[str, Any]:
    """
    :param course: A registered course ID
    :return: Its kwargs here: the training kwargs, and drawn heights on the box course
    """
    return {**(DRAWN_BOXES if course == "SkillTree/CheetahBox-v0" else {}), **TRAIN_KWARGS}


def freeze_batch_norm(model: NAF) -> None:
    """
    Keep the model's online batch norm layers in evaluation mode whenever NAF switches the policy to training.

    :param model: The model to change (in place)
    """
    set_training_mode = model.policy.set_training_mode

    def frozen(mode: bool) -> None:
        set_training_mode(mode)
        for net in model.policy.online_nets():
            for module in net.modules():
                if isinstance(module, th.nn.BatchNorm1d):
                    module.eval()

    model.policy.set_training_mode = frozen  # type: ignore[method-assign]


def evaluate(model: NAF, course: str, episodes: int) -> list[tuple[float, float]]:
    """
    :param model: The model
    :param course: A registered course ID
    :param episodes: Number of deterministic episodes
    :return: (unscaled return, final x) of each episode
    """
    env = gym.make(course, **course_kwargs(course))
    results = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + episode)
        episode_return, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            episode_return += float(reward)
            done = terminated or truncated
        results.append((round(episode_return, 1), round(float(info["x_position"]), 1)))
    env.close()
    return results


def fine_tune(
    path: str, course: str, steps: int, learning_starts: int, frozen: bool, seed: int, learning_rate: float | None = None
) -> NAF:
    """
    :param path: The walker (model.zip)
    :param course: The course to fine-tune on
    :param steps: Training steps
    :param learning_starts: Random-action steps before the first update
    :param frozen: Whether the batch norm layers stay in evaluation mode during the updates
    :param seed: The fine-tuning run's seed
    :param learning_rate: The fine-tuning's learning rate (``None``: the walker's)
    :return: The fine-tuned model
    """
    env = ScaleReward(gym.make(course, **course_kwargs(course)), scale=0.1)
    rate = {} if learning_rate is None else {"learning_rate": learning_rate}
    model = NAF.load(path, env=env, device="cpu", learning_starts=learning_starts, seed=seed, **rate)
    if frozen:
        freeze_batch_norm(model)
    model.learn(steps, reset_num_timesteps=True)
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="a saved NAF walker with batch norm (model.zip)")
    parser.add_argument("--course", default="SkillTree/CheetahWalk-v0")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--learning-rate", type=float, default=None)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-course", default=None, help="the course to evaluate on (default: --course)")
    args = parser.parse_args()
    if args.steps < 1 or args.episodes < 1 or not 0 <= args.learning_starts <= args.steps:
        parser.error("--steps and --episodes must be >= 1 and --learning-starts in [0, --steps]")
    if args.learning_rate is not None and not args.learning_rate > 0:
        parser.error(f"--learning-rate must be > 0, got {args.learning_rate}")
    th.set_num_threads(1)
    walker = NAF.load(args.model, device="cpu")
    if not walker.policy.batch_norm:
        parser.error(f"{args.model} has no batch norm (policy_kwargs batch_norm=False): nothing to compare")
    eval_course = args.eval_course or args.course
    print(
        f"fine-tuned on {args.course}, {args.steps} steps ({args.learning_starts} random), seed {args.seed}, "
        f"learning rate {args.learning_rate or walker.learning_rate}; "
        f"(return, final x) per episode on {eval_course}"
    )
    print(f"{'before any update':<22} {evaluate(walker, eval_course, args.episodes)}")
    for name, frozen in (("batch norm updating", False), ("batch norm frozen", True)):
        model = fine_tune(args.model, args.course, args.steps, args.learning_starts, frozen, args.seed, args.learning_rate)
        print(f"{name:<22} {evaluate(model, eval_course, args.episodes)}")


if __name__ == "__main__":
    main()
