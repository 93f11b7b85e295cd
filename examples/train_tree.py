"""Train a skill tree from its YAML spec in Python (what ``python -m sb3_skilltree train-tree`` runs).

python examples/train_tree.py trees/steps.yml --out runs/trees/steps
"""

from __future__ import annotations

import argparse
from pathlib import Path

import sb3_skilltree  # noqa: F401  (registers the SkillTree/* courses)
from sb3_skilltree import load_skill
from sb3_skilltree.tree.spec import load_tree_spec
from sb3_skilltree.tree.train import train_tree


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", type=Path, help="a tree spec, e.g. trees/steps.yml")
    parser.add_argument("--out", type=Path, default=Path("runs/trees/example"), help="output folder")
    args = parser.parse_args()

    tree = load_tree_spec(args.spec)  # every check (keys, graph, spaces, hyperparameters) before any training
    manifest = train_tree(tree, args.out)  # bottom-up; rerunning reuses trained nodes and resumes an interrupted one
    root = load_skill(args.out / manifest["nodes"][tree.root]["file"])
    print(f"{tree.root}: {root!r}")


if __name__ == "__main__":
    main()
