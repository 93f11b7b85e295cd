"""The paper's experiments and the Steps-v1 proof as data: their arms (:mod:`sb3_skilltree.experiments.arms`),
budgets and seeds. Short budgets take the experiment's ``overrides`` (a shorter warm-up than the zoo files').
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from sb3_skilltree.envs import COURSE_IDS
from sb3_skilltree.experiments.arms import Arm, Experiment
from sb3_skilltree.experiments.box import box_experiment
from sb3_skilltree.experiments.settings import JUMP_REWARD_MODES, SHORT_RUN, TRAIN_KWARGS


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
#: The v1 tree's whole budget, rounded up: its skills' chain plus its meta-controller's ~275k-285k low-level steps
#: (skill seed 0; seed 1's chain is 7,367 steps longer and seed 2's 31,332, so trees cost up to ~1.49M: the report
#: prints each).
V1_WHOLE_BUDGET = 1_450_000
#: Name suffixes of the shipped v1 skill pairs (skill seed 0 is ``walk_v1``/``jump_v1``).
V1_SKILL_SEEDS = ("", "_s1", "_s2")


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


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e for e in (_walk(), _slope(), _jump(), box_experiment(), _steps(), _steps_tall(), _steps_v1())
}


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``.

    :param name: one of :data:`EXPERIMENTS`
    :raises ValueError: unknown name (listing the known ones)
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; allowed: {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


__all__ = ["COURSE_IDS", "EXPERIMENTS", "JUMP_REWARD_MODES", "Arm", "Experiment", "get_experiment"]
