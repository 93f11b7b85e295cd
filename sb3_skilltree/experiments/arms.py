"""Arms and experiments: which agents train on which course, for how long, with which seeds, and what they cost.

An arm is a tree node (:func:`arm_nodes`, the same :class:`~sb3_skilltree.tree.spec.NodeSpec` that ``train-tree``
trains, validated alike): it reads its hyperparameters from ``zoo_hyperparams/<algorithm>.yml`` (the course's entry),
with the experiment's ``overrides`` on top; a meta-controller's children are shipped skills. Budgets are in low-level
environment steps for flat agents and in meta-steps (one skill choice) for meta-controllers. The experiments
themselves are :mod:`sb3_skilltree.experiments.configs`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from sb3_skilltree.common.paths import pretrained_skill, zoo_hyperparams_dir
from sb3_skilltree.options.training_chain import chain_steps, read_training_chain
from sb3_skilltree.tree.spec import NodeSpec, TreeSpecError, parse_node


@dataclass(frozen=True)
class Arm:
    """One agent of an experiment, trained once per seed.

    :param name: folder name under ``runs/<experiment>/`` (letters, digits, ``_``, ``-``)
    :param label: name in tables and plots
    :param algorithm: ``"DDPG"``, ``"NAF"``, ``"TD3"``, ``"SAC"`` (flat agents) or ``"DQN"`` (a meta-controller
        over ``skills``)
    :param course: registered course ID the agent trains on
    :param steps: training budget (env steps; meta-steps for a meta-controller)
    :param env_kwargs: course kwargs for training
    :param eval_kwargs: course kwargs for evaluation (default: the registered course as it is, so every arm of an
        experiment is judged on the same reward)
    :param overrides: hyperparameters replacing the zoo file's
    :param skills: names of shipped skills (``sb3_skilltree/pretrained/<name>.skill.pt``) a meta-controller picks from
    :param option_steps: low-level steps per meta-step (meta-controllers)
    :param group: what the arm is an instance of, for aggregation across arms (e.g. the algorithm over reward modes)
    :param seeds: default seeds of this arm when they differ from the experiment's (e.g. one seed of a very long
        run); an explicit ``--seeds`` applies to every arm
    :param budget_of: name of a meta-controller arm whose whole budget this flat arm gets: that arm's low-level
        steps plus its skills' training steps (kept when :meth:`Experiment.with_steps` changes the budgets)
    :param node_kwargs: more keys of the arm's tree node (a meta-controller's ``include_last_skill``,
        ``observation_extras``), validated as a spec's are
    :param skill_kwargs: per shipped skill, more keys of its pretrained node (``termination``, ``max_steps``)
    :param shipped: a shipped skill evaluated as it is, not trained (``algorithm`` and ``steps`` then say how it was
        trained, for the tables); such an arm has one seed's run, whatever the seed
    :param init_from: another flat arm of the experiment, same algorithm and network, whose finished run of the same
        seed each run of this arm starts from (its final networks and optimiser state; the replay buffer starts
        empty unless ``init_buffer``), as a tree node's ``init_from`` does; its runs go after that arm's and its steps
        count in this arm's whole budget
    :param init_buffer: with ``init_from``, start from that run's final replay buffer too: its transitions come first
        and stay, this run's are added after them (the buffer holds both); that arm must ``keep_buffer``
    :param keep_buffer: a finished run keeps its final replay buffer (``replay_buffer.pkl`` in its folder, for an
        ``init_buffer`` arm to start from), instead of dropping it with the checkpoint
    """

    name: str
    label: str
    algorithm: str
    course: str
    steps: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_kwargs: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)
    skills: tuple[str, ...] = ()
    option_steps: int = 10
    group: str | None = None
    seeds: tuple[int, ...] | None = None
    budget_of: str | None = None
    node_kwargs: dict[str, Any] = field(default_factory=dict)
    skill_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    shipped: str | None = None
    init_from: str | None = None
    init_buffer: bool = False
    keep_buffer: bool = False

    @property
    def is_meta(self) -> bool:
        """Whether this arm is a meta-controller over shipped skills."""
        return bool(self.skills)

    @property
    def fixed_clock(self) -> bool:
        """Whether every option runs ``option_steps`` low-level steps (no skill ends on a termination condition), so
        that :func:`whole_budget` is known before training."""
        return not any("termination" in kwargs for kwargs in self.skill_kwargs.values())

    @property
    def trains(self) -> bool:
        """Whether this arm trains an agent (a ``shipped`` arm only evaluates one)."""
        return self.shipped is None


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments.

    :param name: CLI name
    :param title: what it measures, with the paper's figure
    :param paper_claim: what the paper reported (for the side-by-side in the report)
    :param arms: the agents compared
    :param seeds: default seeds
    :param eval_interval: low-level env steps between evaluations (a meta arm: every ``eval_interval // option_steps``
        meta-steps)
    :param eval_episodes: episodes per evaluation during training
    :param final_episodes: episodes of the final evaluation (the table)
    :param metrics: evaluation metrics shown in the report (keys of the evaluation rows)
    :param hyperparams_dir: folder of the ``<algorithm>.yml`` zoo files (default: the repository's ``zoo_hyperparams``)
    """

    name: str
    title: str
    paper_claim: str
    arms: tuple[Arm, ...]
    seeds: tuple[int, ...] = (0, 1, 2)
    eval_interval: int = 5000
    eval_episodes: int = 3
    final_episodes: int = 10
    metrics: tuple[str, ...] = ("return",)
    hyperparams_dir: str | None = None

    def arm(self, name: str) -> Arm:
        """The arm called ``name``.

        :param name: an arm's ``name``
        """
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise ValueError(f"experiment {self.name!r} has no arm {name!r}; arms: {[a.name for a in self.arms]}")

    def fine_tuned_from(self, arm: Arm) -> list[Arm]:
        """The arms whose runs ``arm``'s runs start from, nearest first: its ``init_from``, that arm's, and so on.

        :param arm: one of the experiment's arms
        :raises ValueError: an ``init_from`` that names no arm of the experiment, or a cycle (naming the arms)
        """
        chain: list[Arm] = []
        current = arm
        while current.init_from is not None:
            names = [a.name for a in self.arms]
            if current.init_from not in names:
                raise ValueError(
                    f"experiment {self.name!r}, arm {current.name!r}: init_from {current.init_from!r} is not one of its "
                    f"arms {names} (if --arms left it out, name it too: its finished runs are not rerun)"
                )
            current = self.arm(current.init_from)
            if current.name in {arm.name, *(a.name for a in chain)}:
                cycle = " -> ".join([arm.name, *(a.name for a in chain), current.name])
                raise ValueError(f"experiment {self.name!r}: the arms' init_from form a cycle: {cycle}")
            chain.append(current)
        return chain

    def earlier_steps(self, arm: Arm) -> int:
        """Low-level steps the runs an arm's run starts from cost (its :meth:`fine_tuned_from` chain; 0 without).

        :param arm: one of the experiment's arms
        """
        return sum(base.steps for base in self.fine_tuned_from(arm))

    def with_steps(self, steps: int) -> Experiment:
        """The experiment with every flat arm's budget set to ``steps`` (meta arms: ``steps // option_steps``).

        :param steps: low-level step budget per run
        """
        arms = [
            a if not a.trains else replace(a, steps=max(1, steps // a.option_steps) if a.is_meta else steps) for a in self.arms
        ]
        by_name = {a.name: a for a in arms}
        for i, arm in enumerate(arms):
            if arm.budget_of is not None:
                meta = by_name[arm.budget_of]
                arms[i] = replace(arm, steps=whole_budget(meta))
        return replace(self, arms=tuple(arms))


def arm_nodes(arm: Arm, seed: int = 0, hyperparams_dir: str | Path | None = None) -> tuple[NodeSpec, list[NodeSpec]]:
    """The arm as a tree node and its children (the shipped skills it picks from), checked as a spec's nodes are.

    :param arm: the arm
    :param seed: the run's seed
    :param hyperparams_dir: folder of the ``<algorithm>.yml`` zoo files (default: the package's ``zoo_hyperparams``)
    :raises TreeSpecError: a missing zoo file or skill, an override the algorithm does not accept, a ``node_kwargs`` or
        ``skill_kwargs`` key a node does not take or a skill the arm does not pick from, ... (naming the arm)
    """
    folder = Path(hyperparams_dir).absolute() if hyperparams_dir is not None else zoo_hyperparams_dir()
    unknown = sorted(set(arm.skill_kwargs) - set(arm.skills))
    if unknown:
        raise TreeSpecError(f"arm {arm.name!r}: skill_kwargs for {unknown}, which are not among its skills {list(arm.skills)}")
    raw: dict[str, Any] = {
        "algorithm": arm.algorithm.lower(),
        "course": arm.course,
        "env_kwargs": arm.env_kwargs,
        "hyperparams": str(folder / f"{arm.algorithm.lower()}.yml"),
        "overrides": arm.overrides,
        "steps": arm.steps,
        "seed": seed,
    }
    if arm.is_meta:
        raw.update(children=list(arm.skills), option_steps=arm.option_steps)
    taken = sorted(set(arm.node_kwargs) & set(raw))
    if taken:
        raise TreeSpecError(f"arm {arm.name!r}: node_kwargs {taken} are the arm's own fields; set them on the Arm")
    raw.update(arm.node_kwargs)
    children = [
        parse_node(name, {**arm.skill_kwargs.get(name, {}), "pretrained": name}, folder, f"arm {arm.name!r}: skill {name!r}")
        for name in arm.skills
    ]
    return parse_node(arm.name, raw, folder, f"arm {arm.name!r}"), children


def whole_budget(arm: Arm) -> int:
    """Low-level steps an arm's agent costs: its own budget (a meta-controller: meta-steps x ``option_steps``) plus what
    training its shipped skills cost (:func:`skill_training_steps`).

    :param arm: the arm
    """
    return arm.steps * arm.option_steps + skill_training_steps(arm) if arm.is_meta else arm.steps


def skill_training_steps(arm: Arm) -> int:
    """Low-level steps training the arm's shipped skills cost, every node they were built from counted once (the union
    of their files' training chains, :mod:`sb3_skilltree.options.training_chain`; 0 for a flat arm).

    :param arm: the arm
    """
    return chain_steps(*(read_training_chain(pretrained_skill(name)) for name in arm.skills))


def shipped_training_steps(arm: Arm) -> int:
    """Low-level steps training a ``shipped`` arm's skill cost, its whole training chain.

    :param arm: a shipped arm
    """
    return chain_steps(read_training_chain(pretrained_skill(arm.shipped))) if arm.shipped else 0
