"""Learning curves of NAF vs SB3 DDPG: mean evaluation return against environment steps.

Hyperparameters come from rl-zoo3 style YAML files: NAF from ``zoo_hyperparams/naf.yml`` and DDPG from the
tuned ``hyperparams/ddpg.yml`` shipped with rl-zoo3 (``HalfCheetah-v5`` falls back to its ``HalfCheetah-v4``
entry). ``--override algo:key=value`` changes one of them (the value is parsed as YAML), e.g. for tuning.

Each (algo, seed) run writes ``<out>/<env>__<algo>__seed<k>.csv`` as soon as it ends, so runs can be done one
at a time (and resumed); ``--plot-only`` rebuilds ``<out>/<env>.csv`` (all runs) and ``<out>/<env>.png``
(mean and min/max over seeds) from whatever run files exist.

Examples::

    python benchmarks/naf_learning.py --env Pendulum-v1 --algos naf ddpg --seeds 0 1 2 --steps 15000 \
        --eval-interval 1000 --out /tmp/naf_results
    python benchmarks/naf_learning.py --env HalfCheetah-v5 --algos naf --seeds 0 --steps 100000 \
        --eval-interval 5000 --out /tmp/naf_results
    python benchmarks/naf_learning.py --env HalfCheetah-v5 --algos naf --seeds 0 --steps 100000 \
        --eval-interval 10000 --out /tmp/naf_scaled \
        --override 'naf:env_wrapper=[{sb3_skilltree.wrappers.ScaleReward: {scale: 0.1}}]'
    python benchmarks/naf_learning.py --env Pendulum-v1 --plot-only --out /tmp/naf_results

Entries are read by ``sb3_skilltree.hyperparams`` (the package's one zoo reader). An ``env_wrapper`` entry (in the
YAML or as an override; classes from its allow-list only) wraps the training and evaluation envs outside ``Monitor``,
as rl-zoo3 does, so the returns reported stay those of the unwrapped task. ``--diagnose`` (NAF) also
prints, at each evaluation, the share of mu at the bounds on replay states with batch norm in eval and in train mode
(``mu_saturation_report``); it draws from its own generator, so the run's curve is the same with or without it.
"""

from __future__ import annotations

import argparse
import csv
import glob
import os
import time
from copy import deepcopy
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_skilltree.common import paths
from sb3_skilltree.common.algorithms import algorithm_class
from sb3_skilltree.hyperparams import entry_kwargs, read_zoo_file, wrap_env
from sb3_skilltree.naf import NAF
from sb3_skilltree.naf.naf import MU_SATURATION

#: The algorithms compared (names for ``algorithm_class``)
ALGOS = ("ddpg", "naf")
FIELDS = ["env", "algo", "seed", "timesteps", "mean_return", "std_return", "wall_time_s", "saturated"]


def hyperparams_file(algo: str) -> Path:
    """
    :param algo: ``naf`` or ``ddpg``
    :return: The YAML file its hyperparameters are read from
    """
    if algo == "naf":
        return paths.hyperparams_file("naf")
    import rl_zoo3

    return Path(rl_zoo3.__file__).parent / "hyperparams" / f"{algo}.yml"


def load_hyperparams(algo: str, env_id: str, overrides: list[str]) -> dict[str, Any]:
    """
    Read the rl-zoo3 entry of ``env_id`` (``-v5`` falls back to ``-v4``) and apply ``algo:key=value`` overrides.

    :param algo: ``naf`` or ``ddpg``
    :param env_id: Gymnasium environment ID
    :param overrides: Overrides as ``algo:key=value`` strings
    :return: The raw hyperparameters (still in rl-zoo3 form)
    """
    table = read_zoo_file(hyperparams_file(algo))
    key = env_id if env_id in table else env_id.replace("-v5", "-v4")
    if key not in table:
        raise KeyError(f"No {algo} hyperparameters for {env_id} in {hyperparams_file(algo)}")
    params = dict(table[key])
    for item in overrides:
        target, _, assignment = item.partition(":")
        if target != algo:
            continue
        name, _, value = assignment.partition("=")
        parsed = yaml.safe_load(value)
        if isinstance(parsed, str):  # YAML 1.1 reads "3e-4" (no dot) as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        params[name] = parsed
    return params


class CurveCallback(BaseCallback):
    """
    Evaluate the deterministic policy every ``interval`` environment steps and keep the returns, and the
    fraction of action entries at the bounds (``|a| > MU_SATURATION``, 0.99, in the scaled space [-1, 1]): a policy stuck there
    (e.g. a NAF mu(x) in tanh's flat tails) shows up as a fraction near 1.

    :param eval_env: Environment to evaluate on (separate from the training one)
    :param interval: Environment steps between evaluations
    :param n_episodes: Episodes per evaluation
    :param diagnose: NAF only: also print where ``mu`` saturates, see ``mu_saturation_report``
    """

    def __init__(self, eval_env: gym.Env, interval: int, n_episodes: int, diagnose: bool = False):
        super().__init__()
        self.eval_env = eval_env
        self.interval = interval
        self.n_episodes = n_episodes
        self.diagnose = diagnose
        # Its own generator, so that the diagnosis leaves the run's random streams (and so its curve) as they are
        self.rng = np.random.default_rng(0)
        self.curve: list[tuple[int, float, float, float]] = []

    def _on_step(self) -> bool:
        if self.num_timesteps % self.interval == 0:
            saturated: list[float] = []

            def record_saturation(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
                if locals_["i"] == 0:  # one entry per vectorized step (i runs over the envs)
                    scaled = self.model.policy.scale_action(np.asarray(locals_["actions"]))
                    saturated.append(float(np.mean(np.abs(scaled) > MU_SATURATION)))

            returns, _ = evaluate_policy(
                self.model,
                self.eval_env,
                n_eval_episodes=self.n_episodes,
                deterministic=True,
                return_episode_rewards=True,
                callback=record_saturation,
            )
            fraction = float(np.mean(saturated))
            self.curve.append((self.num_timesteps, float(np.mean(returns)), float(np.std(returns)), fraction))
            print(f"  step {self.num_timesteps:>8d}: return {np.mean(returns):9.1f}  saturated {fraction:5.1%}", flush=True)
            if self.diagnose:
                print(f"             mu saturated {mu_saturation_report(self.model, self.rng)}", flush=True)
        return True


def mu_saturation_report(model: NAF, rng: np.random.Generator, batch_size: int = 256) -> str:
    """
    Where NAF's mu(x) sits at the bounds: the fraction of ``|mu| > MU_SATURATION`` on a uniform replay sample (what
    training regresses on) and on the latest ``batch_size`` replay states (what the policy visits now), each with
    batch norm in eval mode (running statistics: how the policy acts) and in train mode (the minibatch's statistics:
    what the loss sees). The train-mode pass runs on a copy, so the running statistics of the
    model are not touched.

    :param model: A NAF model with a filled replay buffer
    :param rng: Generator for the replay sample
    :param batch_size: States per sample
    :return: One line, e.g. ``replay eval 0.0% train 0.0% | latest eval 41.0% train 2.0%``
    """
    buffer = model.replay_buffer
    if buffer is None or isinstance(buffer.observations, dict):
        raise ValueError("--diagnose needs a NAF model with a replay buffer of Box observations")
    size = buffer.buffer_size if buffer.full else buffer.pos
    latest = (buffer.pos - 1 - np.arange(min(batch_size, size))) % buffer.buffer_size
    samples = {"replay": rng.integers(0, size, batch_size), "latest": latest}
    model.policy.set_training_mode(False)
    copy = deepcopy(model.naf_net).train()
    parts = []
    for name, indices in samples.items():
        obs = th.as_tensor(buffer.observations[indices, 0], device=model.device)
        with th.no_grad():
            fractions = [float((net(obs).abs() > MU_SATURATION).float().mean()) for net in (model.naf_net, copy)]
        parts.append(f"{name} eval {fractions[0]:5.1%} train {fractions[1]:5.1%}")
    return " | ".join(parts)


def run_one(args: argparse.Namespace, algo: str, seed: int) -> Path:
    """
    Train one model, evaluating it every ``args.eval_interval`` steps, and write its CSV.

    :param args: Parsed command line
    :param algo: ``naf`` or ``ddpg``
    :param seed: Random seed
    :return: The CSV file written
    """
    params = load_hyperparams(algo, args.env, args.override)
    algorithm = algorithm_class(algo)
    n_actions = int(np.prod(gym.make(args.env).action_space.shape))
    kwargs, zoo = entry_kwargs(algorithm, params, f"{hyperparams_file(algo)}: [{args.env}]", n_actions)
    env, eval_env = (wrap_env(Monitor(gym.make(args.env)), zoo.get("env_wrapper", [])) for _ in range(2))
    eval_env.reset(seed=10_000 + seed)
    eval_env.action_space.seed(10_000 + seed)
    print(f"[{algo} seed={seed}] {args.env} {args.steps} steps, hyperparameters: {params}", flush=True)
    model = algorithm(zoo.get("policy", "MlpPolicy"), env, seed=seed, verbose=0, device="cpu", **kwargs)
    callback = CurveCallback(eval_env, args.eval_interval, args.eval_episodes, diagnose=args.diagnose and algo == "naf")
    start = time.perf_counter()
    model.learn(args.steps, callback=callback)
    wall = time.perf_counter() - start

    out = Path(args.out) / f"{args.env.replace('/', '_')}__{algo}__seed{seed}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(FIELDS)
        for step, mean, std, fraction in callback.curve:
            writer.writerow([args.env, algo, seed, step, f"{mean:.2f}", f"{std:.2f}", f"{wall:.0f}", f"{fraction:.4f}"])
    final = callback.curve[-1][1] if callback.curve else float("nan")
    print(f"[{algo} seed={seed}] done in {wall:.0f}s, last eval return {final:.1f} -> {out}", flush=True)
    return out


def collect(out_dir: str, env_id: str) -> list[dict[str, str]]:
    """
    :param out_dir: Folder of the run CSVs
    :param env_id: Environment ID
    :return: All rows of all runs of ``env_id``
    """
    rows: list[dict[str, str]] = []
    for path in sorted(glob.glob(os.path.join(out_dir, f"{env_id.replace('/', '_')}__*__seed*.csv"))):
        with open(path) as file:
            rows.extend(csv.DictReader(file))
    return rows


def summarize_and_plot(out_dir: str, env_id: str) -> None:
    """
    Write the combined CSV, print a table of the mean return per algorithm at each eval step, and plot it.

    :param out_dir: Folder of the run CSVs
    :param env_id: Environment ID
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = collect(out_dir, env_id)
    if not rows:
        print(f"No runs for {env_id} in {out_dir}")
        return
    stem = os.path.join(out_dir, env_id.replace("/", "_"))
    with open(f"{stem}.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)

    fig, ax = plt.subplots(figsize=(6, 4))
    for algo in sorted({r["algo"] for r in rows}):
        by_step: dict[int, list[float]] = {}
        for r in rows:
            if r["algo"] == algo:
                by_step.setdefault(int(r["timesteps"]), []).append(float(r["mean_return"]))
        steps = sorted(by_step)
        seeds = sorted({r["seed"] for r in rows if r["algo"] == algo})
        mean = np.array([np.mean(by_step[s]) for s in steps])
        low = np.array([np.min(by_step[s]) for s in steps])
        high = np.array([np.max(by_step[s]) for s in steps])
        (line,) = ax.plot(steps, mean, label=f"{algo.upper()} ({len(seeds)} seed{'s' if len(seeds) > 1 else ''})")
        ax.fill_between(steps, low, high, alpha=0.2, color=line.get_color())
        print(f"{env_id} {algo}: seeds {seeds}")
        for s in steps:
            print(f"  {s:>8d}  mean {np.mean(by_step[s]):9.1f}  per seed {[round(v, 1) for v in by_step[s]]}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean evaluation return")
    ax.set_title(env_id)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(f"{stem}.png", dpi=100)
    print(f"wrote {stem}.csv and {stem}.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Pendulum-v1", help="Gymnasium environment ID")
    parser.add_argument("--algos", nargs="+", default=["naf", "ddpg"], choices=ALGOS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=15_000, help="Environment steps per run")
    parser.add_argument("--eval-interval", type=int, default=1_000, help="Environment steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=5, help="Episodes per evaluation (deterministic policy)")
    parser.add_argument("--out", default="naf_results", help="Output folder for CSVs and the PNG")
    parser.add_argument("--override", nargs="+", action="extend", default=[], help="Overrides: algo:key=value (repeatable)")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    parser.add_argument("--diagnose", action="store_true", help="NAF: print where mu saturates (batch norm eval/train)")
    parser.add_argument("--plot-only", action="store_true", help="Only rebuild the combined CSV and the plot")
    args = parser.parse_args()
    th.set_num_threads(args.threads)

    if not args.plot_only:
        for algo in args.algos:
            for seed in args.seeds:
                run_one(args, algo, seed)
    summarize_and_plot(args.out, args.env)


if __name__ == "__main__":
    main()
