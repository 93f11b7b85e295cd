"""The paper's experiments as data: which agents (arms) train on which course, for how long, with which seeds.

An arm is a tree node (:func:`arm_nodes`, the same :class:`~sb3_skilltree.tree.spec.NodeSpec` that ``train-tree``
trains, validated alike): it reads its hyperparameters from ``zoo_hyperparams/<algorithm>.yml`` (the course's entry),
with the experiment's ``overrides`` on top (shorter warm-up for the short budgets a 2-core CPU allows); a
meta-controller's children are shipped skills. Budgets are in low-level environment steps for flat agents and in
meta-steps (one skill choice) for meta-controllers.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from sb3_skilltree.common.paths import pretrained_skill, zoo_hyperparams_dir
from sb3_skilltree.envs import COURSE_IDS
from sb3_skilltree.options import read_low_level_steps
from sb3_skilltree.tree.spec import NodeSpec, TreeSpecError, parse_node

#: Reward variants the paper tried for the jumping skill (section 5.2): dense forward reward, a bonus for
#: standing on the box, a reward for jumping, no torque penalty, sparse rewards for getting onto the box.
JUMP_REWARD_MODES = ("dense", "box_bonus", "jump", "no_torque", "sparse")
#: The course settings the shipped skills and flat baselines trained with (a flip ends the episode, -20 per flip).
TRAIN_KWARGS: dict[str, Any] = {"terminate_when_flipped": True, "flip_penalty": 20.0}
#: Short runs: start learning after 2k random steps instead of the zoo files' 5k-10k.
SHORT_RUN: dict[str, Any] = {"learning_starts": 2000}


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
    :param skill_steps: the low-level steps the arm's skills cost, when their files' own counts leave some out (a skill
        fine-tuned from others records only its last node's); None: the files' counts
    :param shipped: a shipped skill evaluated as it is, not trained (``algorithm`` and ``steps`` then say how it was
        trained, for the tables); such an arm has one seed's run, whatever the seed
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
    skill_steps: int | None = None
    shipped: str | None = None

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
    folder = Path(hyperparams_dir) if hyperparams_dir is not None else zoo_hyperparams_dir()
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
    """Low-level steps an arm's agent costs: its own budget (a meta-controller: meta-steps x ``option_steps``) plus its
    shipped skills' recorded training steps.

    :param arm: the arm
    """
    return arm.steps * arm.option_steps + skill_training_steps(arm) if arm.is_meta else arm.steps


def skill_training_steps(arm: Arm) -> int:
    """Low-level steps the arm's shipped skills were trained for (their files' metadata; 0 for a flat arm).

    :param arm: the arm (its ``skill_steps`` when set)
    """
    if arm.skill_steps is not None:
        return arm.skill_steps
    return sum(read_low_level_steps(pretrained_skill(name)) for name in arm.skills)


def _walk() -> Experiment:
    course = "SkillTree/CheetahWalk-v0"
    return Experiment(
        name="walk",
        title="Walking skill: DDPG vs NAF on CheetahWalk-v0 (paper Fig 4)",
        paper_claim="NAF performs much better than DDPG for the walking skill.",
        arms=tuple(Arm(algo.lower(), algo, algo, course, 30_000, overrides=SHORT_RUN, group=algo) for algo in ("DDPG", "NAF")),
        metrics=("return", "success"),
    )


def _slope() -> Experiment:
    return Experiment(
        name="slope",
        title="Slope without and with a run-up (paper Figs 5-6), DDPG",
        paper_claim=(
            "Much better with a run-up; open question whether from momentum on the slope or from the easier flat "
            "part adding reward. Answered here by the reward per step on the ramp alone (torso between the ramp's "
            "foot and top), the return earned there, and how often the top is reached (obstacles cleared)."
        ),
        arms=(
            Arm("no_run_up", "no run-up (case 1)", "DDPG", "SkillTree/CheetahSlope-v0", 30_000, overrides=SHORT_RUN),
            Arm("run_up", "run-up (case 2)", "DDPG", "SkillTree/CheetahSlopeRunUp-v0", 30_000, overrides=SHORT_RUN),
        ),
        metrics=("return", "section_reward_per_step", "section_return", "obstacles_cleared"),
    )


def _jump() -> Experiment:
    course = "SkillTree/CheetahBox-v0"
    arms = tuple(
        Arm(
            f"{algo.lower()}_{mode}",
            f"{algo}, {mode} reward",
            algo,
            course,
            15_000,
            env_kwargs={"reward_mode": mode},
            overrides=SHORT_RUN,
            group=algo,
        )
        for algo in ("DDPG", "NAF")
        for mode in JUMP_REWARD_MODES
    )
    return Experiment(
        name="jump",
        title="Jumping skill: DDPG vs NAF on CheetahBox-v0 over the paper's reward variants (Figs 7-8)",
        paper_claim="At most ~30 % success with any reward variant; NAF ahead of DDPG; flips after the jump.",
        arms=arms,
        seeds=(0, 1),
        metrics=("return", "obstacles_cleared", "success", "flipped"),
    )


def _steps_comparison(
    name: str, title: str, paper_claim: str, course_kwargs: dict[str, Any], equal_seeds: tuple[int, ...] | None
) -> Experiment:
    """The tree over the shipped walk/jump skills against flat DDPG at its meta budget and at its whole budget.

    :param course_kwargs: ``CheetahSteps-v0`` kwargs for training and evaluation (training adds :data:`TRAIN_KWARGS`)
    :param equal_seeds: default seeds of the long equal-budget arm (None: the experiment's)
    """
    course = "SkillTree/CheetahSteps-v0"
    train, evaluation = {**TRAIN_KWARGS, **course_kwargs}, dict(course_kwargs)
    flat: dict[str, Any] = {"env_kwargs": train, "eval_kwargs": evaluation, "overrides": SHORT_RUN}
    return Experiment(
        name=name,
        title=title,
        paper_claim=paper_claim,
        arms=(
            Arm(
                "tree",
                "DQN over walk, jump",
                "DQN",
                course,
                2000,
                env_kwargs=train,
                eval_kwargs=evaluation,
                skills=("walk", "jump"),
            ),
            Arm("ddpg", "flat DDPG (meta budget)", "DDPG", course, 20_000, **flat),
            # The tree's ~20k meta-controller steps plus the 140k its shipped skills trained for (~40-55 min per seed here).
            Arm(
                "ddpg_equal",
                "flat DDPG (equal budget, skills counted)",
                "DDPG",
                course,
                160_000,
                seeds=equal_seeds,
                budget_of="tree",
                **flat,
            ),
        ),
        eval_interval=500,
        metrics=("return", "obstacles_cleared", "success", "flipped"),
    )


def _steps() -> Experiment:
    return _steps_comparison(
        "steps",
        "Steps: DQN meta-controller over the shipped walk/jump skills vs flat DDPG (Figs 9-10)",
        "The meta-controller beat the flat DDPG baseline by about 20 reward points.",
        course_kwargs={},
        equal_seeds=(0,),
    )


#: Steps the shipped walker and the flat baselines have not seen: 0.4-0.6 m, about the cheetah's resting hip height.
TALL_STEPS: dict[str, Any] = {"step_height_range": [0.4, 0.6]}


def _steps_tall() -> Experiment:
    base = _steps_comparison(
        "steps_tall",
        "Tall steps (0.4-0.6 m): DQN over the shipped walk/jump skills vs flat DDPG, trained on those steps",
        "Not in the paper: its steps course gives no heights. Here the boxes are as tall as the cheetah's hips.",
        course_kwargs=TALL_STEPS,
        equal_seeds=None,
    )
    # The same tree and skill recipe at half and at a quarter of the skills' training (walk 40k / 20k, jump fine-tuned
    # 20k / 10k from it; the quarter tree also gets half the meta-steps), and the half budget split differently (walk
    # 60k, jump 10k, 1000 meta-steps), each against flat DDPG with the same whole budget: where on the budget axis,
    # and with which split, the reuse of skills pays.
    # The mid tree also with skills trained on seeds 1 and 2 (its DQN seeds only vary the meta-controller).
    small, tiny = _tree(base, "small", 2000), _tree(base, "tiny", 1000)
    mids = tuple(_tree(base, size, 1000) for size in ("mid", "mid_s1", "mid_s2"))
    small_equal = _equal_budget(base, small, 80_000)  # 20k meta-controller steps + 40k + 20k (mid: 10k + 60k + 10k)
    tiny_equal = _equal_budget(base, tiny, 40_000)  # 10k meta-controller steps + 20k + 10k
    return replace(base, arms=(*base.arms, small, small_equal, *mids, tiny, tiny_equal))


def _tree(base: Experiment, size: str, meta_steps: int) -> Arm:
    """The experiment's ``tree`` arm over the shipped ``walk_<size>`` / ``jump_<size>`` skills instead.

    :param base: experiment with a ``tree`` arm to copy
    :param size: suffix of the skills' and the arm's names
    :param meta_steps: the tree's meta-steps
    """
    skills = (f"walk_{size}", f"jump_{size}")
    return replace(
        base.arm("tree"), name=f"tree_{size}", label=f"DQN over {', '.join(skills)}", steps=meta_steps, skills=skills
    )


def _equal_budget(base: Experiment, tree: Arm, steps: int) -> Arm:
    """The experiment's ``ddpg_equal`` arm with ``tree``'s whole budget.

    :param base: experiment with a ``ddpg_equal`` arm to copy
    :param tree: the meta arm whose whole budget this is
    :param steps: that budget in low-level steps (:meth:`Experiment.with_steps` recomputes it; a test checks it
        against the skill files)
    """
    size = tree.name.removeprefix("tree_")
    label = f"flat DDPG ({size} tree's equal budget)"
    return replace(base.arm("ddpg_equal"), name=f"ddpg_equal_{size}", label=label, steps=steps, budget_of=tree.name)


V1_COURSE = "SkillTree/CheetahSteps-v1"
#: Where the v1 skills hand over, as the gates' rule does (trees/steps_v1_tree.yml): the walker ends with a tall box
#: 3.5 m ahead of its nose, the jumper once its rear is 1.5 m past one; either after at most 200 steps.
V1_SKILL_KWARGS = (
    {"max_steps": 200, "termination": {"name": "obstacle_within", "distance": 3.5, "min_height": 0.4}},
    {"max_steps": 200, "termination": {"name": "past_obstacle", "distance": 1.5, "min_height": 0.4}},
)
#: Low-level steps of every node under trees/steps_v1.yml's walk_v1 and jump_v1 on seed 0, the run-ups of start_from
#: included: walk 80,000 + walk_v1 220,000 + walk_low 100,000 + jump_window 283,823 + jump_long_boxes 294,716 +
#: jump_v1 196,673 (the skill files record only their own node's).
V1_SKILL_CHAIN_STEPS = 1_175_212
#: The v1 tree's whole budget, rounded up: its skills' chain plus its meta-controller's ~275k-285k low-level steps.
V1_WHOLE_BUDGET = 1_450_000
#: Name suffixes of the shipped v1 skill pairs (skill seed 0 is ``walk_v1``/``jump_v1``).
V1_SKILL_SEEDS = ("",)


def _steps_v1() -> Experiment:
    def tree(suffix: str) -> Arm:
        skills = (f"walk_v1{suffix}", f"jump_v1{suffix}")
        return Arm(
            f"tree{suffix}",
            f"DQN over {', '.join(skills)}",
            "DQN",
            V1_COURSE,
            20_000,
            env_kwargs={"reward_mode": "task", "flip_penalty": 50.0},
            skills=skills,
            option_steps=200,
            group="tree",
            node_kwargs={"include_last_skill": True, "observation_extras": ["next_obstacle_distance", "next_obstacle_height"]},
            skill_kwargs=dict(zip(skills, V1_SKILL_KWARGS, strict=True)),
            skill_steps=V1_SKILL_CHAIN_STEPS,
        )

    def alone(role: str, suffix: str) -> Arm:
        name = f"{role}_v1{suffix}"
        return Arm(f"{role}_alone{suffix}", f"{name} alone", "DDPG", V1_COURSE, 1, group=f"{role} alone", shipped=name)

    seeds = V1_SKILL_SEEDS
    return Experiment(
        name="steps_v1",
        title="Steps-v1: DQN over the v1 walker and jumper vs each skill alone and flat DDPG at the whole budget",
        paper_claim="The meta-controller beat the flat DDPG baseline by about 20 reward points (on the paper's steps).",
        arms=(
            *(tree(s) for s in seeds),
            *(alone(role, s) for role in ("walk", "jump") for s in seeds),
            Arm(
                "ddpg_equal",
                "flat DDPG (whole budget)",
                "DDPG",
                V1_COURSE,
                V1_WHOLE_BUDGET,
                {"flip_penalty": 50.0},
                seeds=(0,),
            ),
        ),
        seeds=tuple(range(10)),
        eval_interval=100_000,
        eval_episodes=5,
        final_episodes=100,
        metrics=("success", "tall_cleared", "low_cleared", "flips_per_100m", "finish_steps", "return"),
    )


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (_walk(), _slope(), _jump(), _steps(), _steps_tall(), _steps_v1())}


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``.

    :param name: one of :data:`EXPERIMENTS`
    :raises ValueError: unknown name (listing the known ones)
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; allowed: {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


__all__ = ["COURSE_IDS", "EXPERIMENTS", "JUMP_REWARD_MODES", "Arm", "Experiment", "arm_nodes", "get_experiment"]
