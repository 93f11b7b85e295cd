"""Overhead of the Ray backend against the local process pool, on the same cores (overhead, not speed-up).

    python benchmarks/ray_overhead.py --runs 4 --steps 3000 --rounds 2

Starts a local Ray cluster of two nodes with one CPU each (``ray.cluster_utils.Cluster``, real processes), then
runs the same experiment (``--runs`` seeds of DDPG on ``SkillTree/CheetahWalk-v0``, the zoo's network) with the
local pool (``--workers 2``) and on Ray, alternating which goes first in each round so that machine noise hits both
alike. Prints the cluster's start-up time, each backend's wall-clock per round, the mean time per run and the
ratio Ray / local of the median wall-clocks.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from sb3_skilltree.experiments import Arm, Experiment, run_experiment


def experiment(runs: int, steps: int) -> Experiment:
    """``runs`` seeds of one DDPG arm, evaluated once at the end."""
    arm = Arm("ddpg", "DDPG", "DDPG", "SkillTree/CheetahWalk-v0", steps, overrides={"learning_starts": 1000})
    return Experiment(
        "overhead", "overhead", "-", (arm,), seeds=tuple(range(runs)), eval_interval=steps, eval_episodes=1, final_episodes=1
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=4, help="runs (seeds) per backend and round")
    parser.add_argument("--steps", type=int, default=3000, help="training steps of each run")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()

    from ray.cluster_utils import Cluster

    started = time.perf_counter()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1}, enable_token_auth=False)
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    print(f"2-node Ray cluster up in {time.perf_counter() - started:.1f} s")
    walls: dict[str, list[float]] = {"local": [], "ray": []}
    try:
        for round_ in range(args.rounds):
            order = ["local", "ray"] if round_ % 2 == 0 else ["ray", "local"]
            for backend in order:
                folder = Path(tempfile.mkdtemp(prefix=f"overhead-{backend}-"))
                kwargs = {"workers": 2} if backend == "local" else {"backend": "ray", "address": cluster.address}
                started = time.perf_counter()
                exp = experiment(args.runs, args.steps)
                run_experiment(exp, runs_dir=folder, progress_bar=False, log=lambda _: None, **kwargs)
                walls[backend].append(time.perf_counter() - started)
                shutil.rmtree(folder)
                print(f"round {round_ + 1}: {backend:5s} {walls[backend][-1]:7.1f} s")
    finally:
        cluster.shutdown()
    for backend, values in walls.items():
        per_run = statistics.median(values) * 2 / args.runs  # two runs at a time
        print(f"{backend:5s} median {statistics.median(values):7.1f} s ({per_run:.1f} s per run on one core)")
    print(f"ray / local: {statistics.median(walls['ray']) / statistics.median(walls['local']):.3f}")


if __name__ == "__main__":
    main()
