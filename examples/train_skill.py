"""Train one skill (an SB3 off-policy agent) on a SkillTree course, save it and report its evaluation.

    python examples/train_skill.py --algo ddpg --env SkillTree/CheetahWalk-v0 --steps 80000 --seed 0 --out runs/walk
    python examples/train_skill.py --algo ddpg --env SkillTree/CheetahBox-v0 --env-kwargs '{"box_height": null}' ...
    python examples/train_skill.py --env SkillTree/CheetahSteps-v0 --steps 180000 --save-at 40000 --out runs/flat
    python examples/train_skill.py --env SkillTree/CheetahBox-v0 --init-from runs/walk/model.zip ... (fine-tune)
    python examples/train_skill.py --algo naf --batch-norm --env SkillTree/CheetahWalk-v0 --out runs/walk_naf

Writes ``<out>/model.zip`` (SB3 format), ``<out>/monitor.csv`` and ``<out>/evaluation.json`` (mean return,
success rate, flip rate and obstacles cleared over ``--eval-episodes`` seeded episodes).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise

import sb3_skilltree  # noqa: F401  (registers SkillTree/*)
from sb3_skilltree.common.algorithms import algorithm_class
from sb3_skilltree.evaluation import evaluate

ALGOS = ("ddpg", "naf", "sac", "td3")  # the continuous-action algorithms of sb3_skilltree.common.algorithms


class SaveAt(BaseCallback):
    """Save the model when training reaches each of the given step counts (``<out>/model_<steps>.zip``)."""

    def __init__(self, steps: list[int], out: Path) -> None:
        super().__init__()
        self.pending = sorted(steps)
        self.out = out

    def _on_step(self) -> bool:
        while self.pending and self.num_timesteps >= self.pending[0]:
            self.model.save(self.out / f"model_{self.pending.pop(0)}.zip")
        return True


def evaluate_model(model, env_id: str, env_kwargs: dict, episodes: int, seed: int) -> dict:
    """Deterministic evaluation on seeded episodes: return, success, flips, obstacles cleared."""
    stats = evaluate(gym.make(env_id, **env_kwargs), lambda obs: model.predict(obs, deterministic=True)[0], episodes, seed)
    returns = [s.episode_return for s in stats]
    return {
        "episodes": episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "success_rate": float(np.mean([s.success for s in stats])),
        "flip_rate": float(np.mean([s.flipped for s in stats])),
        "mean_obstacles_cleared": float(np.mean([s.obstacles_cleared for s in stats])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="ddpg")
    parser.add_argument("--env", default="SkillTree/CheetahWalk-v0")
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON dict for gymnasium.make")
    parser.add_argument("--steps", type=int, default=80_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument("--learning-starts", type=int, default=5_000)
    parser.add_argument("--noise-std", type=float, default=0.1)
    parser.add_argument("--batch-norm", action="store_true", help="NAF only: batch normalisation (policy_kwargs batch_norm)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--init-from", type=Path, default=None, help="start from this model's weights (fine-tuning)")
    parser.add_argument("--save-at", type=int, nargs="*", default=[], help="also save the model at these step counts")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if args.batch_norm and args.algo != "naf":
        parser.error(f"--batch-norm is a NAF policy option, not one of {args.algo}'s")

    th.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    env = Monitor(gym.make(args.env, **args.env_kwargs), str(args.out / "monitor"), info_keywords=("is_success",))
    n_actions = env.action_space.shape[0]
    kwargs: dict = {}
    if args.algo != "sac":
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_actions), args.noise_std * np.ones(n_actions))
    model = algorithm_class(args.algo)(
        "MlpPolicy",
        env,
        learning_rate=args.learning_rate,
        buffer_size=min(1_000_000, args.steps),
        learning_starts=args.learning_starts,
        batch_size=256,
        policy_kwargs={"net_arch": args.net_arch} | ({"batch_norm": True} if args.batch_norm else {}),
        seed=args.seed,
        verbose=0,
        **kwargs,
    )
    if args.init_from is not None:
        model.set_parameters(str(args.init_from), exact_match=True, device="cpu")
    start = time.time()
    model.learn(args.steps, callback=SaveAt(args.save_at, args.out), progress_bar=False)
    wall = time.time() - start
    model.save(args.out / "model.zip")
    result = {
        "command": vars(args) | {"out": str(args.out), "init_from": str(args.init_from) if args.init_from else None},
        "train_wall_seconds": wall,
        "evaluation": evaluate_model(model, args.env, args.env_kwargs, args.eval_episodes, seed=10_000),
    }
    (args.out / "evaluation.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
