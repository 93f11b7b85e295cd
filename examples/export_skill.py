"""Turn a trained SB3 ``.zip`` (your own, trusted) into a safe skill file (weights + JSON, no pickle).

    python examples/export_skill.py runs/walk_ddpg_s0/model.zip --algo DDPG --name walk \\
        --max-steps 10 --out sb3_skilltree/pretrained/walk.skill.pt --evaluation runs/walk_ddpg_s0/evaluation.json

The evaluation JSON written by ``examples/train_skill.py`` (its command, seed, steps and scores) is kept in
the skill file's metadata, so the file says how to reproduce it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sb3_skilltree.common.algorithms import algorithm_class
from sb3_skilltree.options import Skill, save_skill


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("zip", type=Path, help="SB3 model .zip (loading it runs its pickles: only your own files)")
    parser.add_argument("--algo", required=True, help="DDPG, TD3, SAC, NAF or DQN")
    parser.add_argument("--name", required=True, help="skill name")
    parser.add_argument("--max-steps", type=int, default=10, help="low-level steps per invocation")
    parser.add_argument("--evaluation", type=Path, default=None, help="evaluation.json from examples/train_skill.py")
    parser.add_argument("--steps", type=int, default=None, help="training steps of this snapshot (default: the run's)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()

    model = algorithm_class(args.algo).load(args.zip, device="cpu")
    metadata = {"source": str(args.zip)}
    if args.evaluation is not None:
        result = json.loads(args.evaluation.read_text())
        command = result["command"]
        metadata.update(
            training_command=command,
            seed=command["seed"],
            steps=command["steps"],
            low_level_steps=command["steps"],
            course=command["env"],
            env_kwargs=command["env_kwargs"],
            evaluation=result["evaluation"],
            train_wall_seconds=result["train_wall_seconds"],
        )
    if args.steps is not None:  # an intermediate snapshot (examples/train_skill.py --save-at): not the final scores
        metadata.update(steps=args.steps, low_level_steps=args.steps)
        metadata.pop("evaluation", None)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    path = save_skill(Skill(model, args.name, args.max_steps), args.out, **metadata)
    print(f"{path} ({path.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
