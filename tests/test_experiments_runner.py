import csv
import json
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest

from sb3_skilltree.experiments import (
    EXPERIMENTS,
    Arm,
    Experiment,
    check_experiment,
    get_experiment,
    run_experiment,
    write_report,
)
from sb3_skilltree.experiments.launch import RunJob, _job
from sb3_skilltree.experiments.runner import run_dir
from sb3_skilltree.tree.spec import TreeSpecError

TINY = {"learning_starts": 100, "policy_kwargs": {"net_arch": [16, 16]}, "buffer_size": 2000}


def tiny_experiment(**changes) -> Experiment:
    arms = (
        Arm("ddpg", "DDPG", "DDPG", "SkillTree/CheetahSlope-v0", 300, overrides=TINY, group="all"),
        Arm("naf", "NAF", "NAF", "SkillTree/CheetahSlopeRunUp-v0", 300, overrides=TINY, group="all"),
    )
    experiment = Experiment(
        name="tiny",
        title="tiny",
        paper_claim="-",
        arms=arms,
        seeds=(0,),
        eval_interval=150,
        eval_episodes=1,
        final_episodes=2,
        metrics=("return", "section_return", "success"),
    )
    return replace(experiment, **changes)


def tiny_meta_experiment() -> tuple[Arm, Experiment]:
    """A DQN over the shipped walk and jump on Steps-v0: 40 meta-steps, evaluated every 200 low-level steps."""
    arm = Arm(
        "tree",
        "tree",
        "DQN",
        "SkillTree/CheetahSteps-v0",
        40,
        skills=("walk", "jump"),
        option_steps=10,
        overrides={"learning_starts": 10, "policy_kwargs": {"net_arch": [16]}},
    )
    return arm, tiny_experiment(arms=(arm,), eval_interval=200, metrics=("return", "obstacles_cleared"))


def read_rows(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def test_every_experiment_passes_its_own_checks(tmp_path):
    for experiment in EXPERIMENTS.values():
        check_experiment(experiment, None, tmp_path)


def test_the_paper_experiments_are_all_there():
    assert set(EXPERIMENTS) == {"walk", "slope", "jump", "box", "steps", "steps_tall", "steps_v1"}
    jump = get_experiment("jump")
    assert {a.env_kwargs["reward_mode"] for a in jump.arms} == {"dense", "box_bonus", "jump", "no_torque", "sparse"}
    assert {a.algorithm for a in jump.arms} == {"DDPG", "NAF"}
    assert all(a.eval_kwargs == {} for a in jump.arms)  # every variant judged on the same course reward
    steps = get_experiment("steps")
    assert steps.arm("tree").is_meta and steps.arm("tree").skills == ("walk", "jump")


def test_run_resume_and_report(tmp_path):
    experiment = tiny_experiment()
    results = run_experiment(
        experiment, runs_dir=tmp_path, workers=1, checkpoint_freq=100, progress_bar=False, log=lambda _: None
    )
    assert [r["arm"]["name"] for r in results] == ["ddpg", "naf"]
    for arm in experiment.arms:
        folder = run_dir(tmp_path, experiment, arm, 0)
        rows = read_rows(folder / "evaluations.csv")
        assert [int(r["timesteps"]) for r in rows] == [150, 300]
        result = json.loads((folder / "result.json").read_text())
        assert result["steps"] == 300 and result["low_level_steps"] == 300
        assert len(result["episodes"]) == 2
        assert result["final"]["return"] == pytest.approx(np.mean([e["return"] for e in result["episodes"]]))
        # The slope section starts at the ramp's foot: every step before it is outside the section.
        assert 0 <= result["final"]["section_steps"] <= 1000
        assert (folder / "monitor.csv").is_file() and (folder / "model.zip").is_file()
        assert not (folder / "checkpoints").exists()
    # Finished runs are read back, not rerun.
    mtime = (run_dir(tmp_path, experiment, experiment.arms[0], 0) / "result.json").stat().st_mtime_ns
    again = run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    assert again == results
    assert (run_dir(tmp_path, experiment, experiment.arms[0], 0) / "result.json").stat().st_mtime_ns == mtime

    text = write_report(experiment, tmp_path)
    assert "| DDPG | 0 | 300 | 300 |" in text and "| NAF | 0 | 300 | 300 |" in text
    assert "Aggregated over the arms" in text
    assert (tmp_path / "tiny" / "report.md").read_text() == text
    assert (tmp_path / "tiny" / "report.png").stat().st_size > 1000
    assert not (tmp_path / "tiny" / "report_budget.png").exists()  # no tree, no whole-budget plot


def test_a_changed_budget_is_refused_before_training(tmp_path):
    experiment = tiny_experiment(arms=tiny_experiment().arms[:1])
    run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    with pytest.raises(ValueError, match="is for a budget of 300 steps, this run asks for 400"):
        check_experiment(experiment.with_steps(400), [0], tmp_path)


def test_meta_controller_arm(tmp_path):
    arm, experiment = tiny_meta_experiment()
    (result,) = run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    assert result["steps"] == 40
    assert 40 <= result["low_level_steps"] <= 400  # meta-steps of at most 10 low-level steps each
    rows = read_rows(run_dir(tmp_path, experiment, arm, 0) / "evaluations.csv")
    assert [int(r["timesteps"]) for r in rows] == [20, 40]  # every 200 low-level steps = 20 meta-steps
    # The shipped skills trained for steps of their own: the report also plots the tree at its whole budget.
    text = write_report(experiment, tmp_path)
    assert "![learning curves at the whole budget](report_budget.png)" in text
    assert (tmp_path / "tiny" / "report_budget.png").stat().st_size > 1000


def test_a_shipped_arm_is_evaluated_not_trained(tmp_path):
    arm = Arm("jump_alone", "jump_v1 alone", "DDPG", "SkillTree/CheetahSteps-v1", 1, shipped="jump_v1")
    experiment = tiny_experiment(arms=(arm,), metrics=("success", "tall_cleared", "flips_per_100m", "finish_steps"))
    (result,) = run_experiment(experiment, seeds=(3, 4), runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    folder = run_dir(tmp_path, experiment, arm, 0)  # one run, whatever the seeds
    assert sorted(p.name for p in folder.iterdir()) == ["lease.log", "result.json"]  # no model, no curve
    # Its budget is its whole chain: its own node's steps plus the nodes it was fine-tuned from and ran up with
    assert result["low_level_steps"] == 196_673 and result["skill_training_steps"] == 1_175_212 - 196_673
    assert len(result["episodes"]) == 2 and all(e["tall_boxes"] == 2 and e["low_boxes"] == 2 for e in result["episodes"])
    final = result["final"]
    tall = sum(e["tall_boxes_cleared"] for e in result["episodes"]) / 4
    assert final["tall_cleared"] == pytest.approx(tall)
    assert final["flips_per_100m"] == pytest.approx(
        100 * sum(e["flipped"] for e in result["episodes"]) / sum(e["distance"] for e in result["episodes"])
    )
    text = write_report(experiment, tmp_path)
    assert "| jump_v1 alone | 0 | shipped | 196673 (+978539 earlier nodes = 1175212) |" in text
    assert "| jump_v1 alone | 1 |" in text  # the group table


def test_a_tree_arm_with_terminations_and_extras_counts_its_choices(tmp_path):
    from sb3_skilltree.experiments.configs import V1_SKILL_KWARGS

    tree = get_experiment("steps_v1").arm("tree")
    arm = replace(tree, steps=30, overrides={"learning_starts": 10, "policy_kwargs": {"net_arch": [16]}}, seeds=(0,))
    experiment = tiny_experiment(arms=(arm,), eval_interval=100_000, metrics=("success", "tall_cleared"))
    (result,) = run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    assert result["steps"] == 30 and result["low_level_steps"] > 30
    counted = sum(sum(by_child.values()) for by_child in result["choices"].values())
    assert counted == sum(e["length"] for e in result["episodes"])  # every step of the final evaluation, once
    assert set(result["choices"]["> 5 m"]) == {"walk_v1", "jump_v1"}
    assert tree.skill_kwargs == {"walk_v1": V1_SKILL_KWARGS[0], "jump_v1": V1_SKILL_KWARGS[1]}
    text = write_report(experiment, tmp_path)
    assert "Where the trees run their last skill" in text and (tmp_path / "tiny" / "choices.png").stat().st_size > 1000


def test_a_tree_arm_runs_its_skills_with_their_skill_kwargs(tmp_path):
    from sb3_skilltree.experiments.training import RunContext
    from sb3_skilltree.options.terminations import ObstacleWithin, PastObstacle

    tree = get_experiment("steps_v1").arm("tree")
    capped = replace(tree, skill_kwargs={**tree.skill_kwargs, "jump_v1": {**tree.skill_kwargs["jump_v1"], "max_steps": 30}})
    for arm, jump_steps in ((tree, 200), (capped, 30)):
        context = RunContext(arm, 0, tmp_path, None)
        walk, jump = context.options.skills  # the shipped files store max_steps 10 and no termination
        assert (walk.max_steps, jump.max_steps) == (200, jump_steps)
        assert walk.termination == ObstacleWithin(distance=3.5, min_height=0.4)
        assert jump.termination == PastObstacle(distance=1.5, min_height=0.4)


def test_parallel_workers(tmp_path):
    experiment = tiny_experiment(seeds=(0, 1), arms=tiny_experiment().arms[1:])
    results = run_experiment(experiment, runs_dir=tmp_path, workers=2, progress_bar=False, log=lambda _: None)
    assert [r["seed"] for r in results] == [0, 1]
    assert results[0]["episodes"] != results[1]["episodes"]  # different seeds, different agents


@pytest.mark.parametrize(
    "arm_changes, error, match",
    [
        ({"course": "SkillTree/NoSuchCourse-v0"}, ValueError, "not a registered environment"),
        ({"algorithm": "PPO"}, ValueError, "unknown algorithm 'PPO'"),
        ({"overrides": {"learning_startz": 5}}, TreeSpecError, "does not accept override 'learning_startz'"),
        ({"env_kwargs": {"reward_mode": "fast"}}, ValueError, "unknown reward_mode 'fast'"),
        ({"steps": 0}, ValueError, "arm 'ddpg': steps must be an integer >= 1, got 0"),
        ({"option_steps": 0}, ValueError, "option_steps must be an integer >= 1, got 0"),
        ({"steps": 300.0}, TypeError, "steps must be an integer"),
        ({"steps": 100}, ValueError, "learning_starts=100 >= the budget of 100 steps"),
        ({"algorithm": "DQN", "skills": ("walk", "fly")}, ValueError, "no shipped skill 'fly'"),
        ({"shipped": "fly"}, ValueError, "no shipped skill 'fly'"),
        ({"shipped": "walk", "skills": ("walk",)}, ValueError, "a shipped arm evaluates one skill"),
        ({"shipped": "walk"}, ValueError, "a shipped arm trains nothing, so its overrides would be ignored"),
        ({"node_kwargs": {"colour": "red"}}, TreeSpecError, "unknown key 'colour' for a leaf node"),
        ({"node_kwargs": {"steps": 5}}, TreeSpecError, r"node_kwargs \['steps'\] are the arm's own fields"),
        (
            {"algorithm": "DQN", "skills": ("walk", "jump"), "skill_kwargs": {"jump": {"termination": {"name": "landed"}}}},
            TreeSpecError,
            "unknown termination 'landed'",
        ),
        (
            {"algorithm": "DQN", "skills": ("walk", "jump"), "skill_kwargs": {"fly": {"max_steps": 5}}},
            TreeSpecError,
            r"skill_kwargs for \['fly'\], which are not among its skills",
        ),
    ],
)
def test_bad_arms_are_refused_before_training(tmp_path, arm_changes, error, match):
    arm = replace(tiny_experiment().arms[0], **arm_changes)
    with pytest.raises(error, match=match):
        run_experiment(tiny_experiment(arms=(arm,)), runs_dir=tmp_path, workers=1, progress_bar=False)
    assert not (tmp_path / "tiny").exists()


def test_bad_seeds(tmp_path):
    with pytest.raises(ValueError, match="seeds"):
        check_experiment(tiny_experiment(), [], tmp_path)
    with pytest.raises(ValueError, match=r"seeds\[1\] must be an integer >= 0, got -1"):
        check_experiment(tiny_experiment(), [0, -1], tmp_path)
    with pytest.raises(TypeError, match=r"seeds\[0\] must be an integer"):
        check_experiment(tiny_experiment(), [1.0], tmp_path)


def test_arm_seeds_and_longest_runs_first(tmp_path):
    long = replace(tiny_experiment().arms[0], name="long", steps=400, seeds=(1,))
    experiment = tiny_experiment(arms=(tiny_experiment().arms[1], long), seeds=(0, 1))
    order: list[str] = []
    results = run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=order.append)
    assert [(r["arm"]["name"], r["seed"]) for r in results] == [("naf", 0), ("naf", 1), ("long", 1)]
    assert not (tmp_path / "tiny" / "long" / "seed0").exists()
    created = sorted((tmp_path / "tiny").glob("*/seed*/result.json"), key=lambda p: p.stat().st_mtime_ns)
    assert created[0].parent.parent.name == "long"  # the 400-step run went first


def test_explicit_seeds_apply_to_every_arm():
    from sb3_skilltree.experiments.runner import arm_seeds

    steps = get_experiment("steps")
    assert arm_seeds(steps, steps.arm("ddpg_equal"), None) == [0]  # its own default: one long seed
    assert arm_seeds(steps, steps.arm("tree"), None) == [0, 1, 2]
    assert arm_seeds(steps, steps.arm("ddpg_equal"), [1, 2]) == [1, 2]
    # Its budget is the tree's: meta-steps x option_steps plus the skills' training steps.
    tree = steps.arm("tree")
    assert steps.arm("ddpg_equal").steps == tree.steps * tree.option_steps + 140_000
    assert steps.with_steps(10_000).arm("ddpg_equal").steps == 150_000


def test_the_v1_tree_counts_its_skills_whole_chain():
    from sb3_skilltree.common.paths import pretrained_skill
    from sb3_skilltree.experiments.arms import skill_training_steps
    from sb3_skilltree.experiments.configs import V1_WHOLE_BUDGET
    from sb3_skilltree.options.training_chain import chain_steps, read_training_chain

    v1 = get_experiment("steps_v1")
    tree = v1.arm("tree")
    walk, jump = (read_training_chain(pretrained_skill(name)) for name in tree.skills)
    # the jumper's chain holds the walker's (it ran up with walk_v1 and both come from walk): counted once
    assert set(walk) < set(jump) and skill_training_steps(tree) == chain_steps(walk, jump) == 1_175_212
    assert sum(walk.values()) + sum(jump.values()) > skill_training_steps(tree)
    shipped_tree = chain_steps(read_training_chain(pretrained_skill("tree_v1")))
    assert not tree.fixed_clock and v1.arm("ddpg_equal").steps == V1_WHOLE_BUDGET >= shipped_tree == 1_449_745


def test_every_equal_budget_arm_gets_its_meta_arms_whole_budget():
    from sb3_skilltree.experiments.arms import skill_training_steps

    checked = 0
    for experiment in EXPERIMENTS.values():
        for arm in experiment.arms:
            if arm.budget_of is not None:
                meta = experiment.arm(arm.budget_of)
                assert arm.steps == meta.steps * meta.option_steps + skill_training_steps(meta), (experiment.name, arm.name)
                assert arm.eval_kwargs == meta.eval_kwargs and arm.course == meta.course  # judged on the same course
                checked += 1
    assert checked == 4


def test_repeated_seeds_or_arms_are_refused(tmp_path):
    with pytest.raises(ValueError, match="seeds must not repeat"):
        check_experiment(tiny_experiment(), [0, 0], tmp_path)
    arm = tiny_experiment().arms[0]
    with pytest.raises(ValueError, match="arm names must be present and unique"):
        check_experiment(tiny_experiment(arms=(arm, arm)), [0], tmp_path)
    with pytest.raises(ValueError, match="experiment 'tiny': eval_episodes must be an integer >= 1, got 0"):
        check_experiment(tiny_experiment(eval_episodes=0), [0], tmp_path)
    with pytest.raises(TypeError, match="eval_interval must be an integer"):
        check_experiment(tiny_experiment(eval_interval=10.0), [0], tmp_path)


def test_an_interrupted_run_with_another_budget_is_refused(tmp_path):
    from sb3_skilltree.checkpoint import STATE

    experiment = tiny_experiment(arms=tiny_experiment().arms[:1])
    checkpoints = run_dir(tmp_path, experiment, experiment.arms[0], 0) / "checkpoints"
    checkpoints.mkdir(parents=True)
    state = {"num_timesteps": 100, "total_timesteps": 999, "algorithm": "DDPG", "complete": False, "extra": {}}
    state["files"] = {"model": "model.zip", "replay_buffer": None}
    (checkpoints / STATE).write_text(json.dumps(state))
    with pytest.raises(ValueError, match="is for a budget of 999 steps, this run asks for 300"):
        check_experiment(experiment, [0], tmp_path)


def test_section_is_the_obstacles_extent():
    import gymnasium as gym

    from sb3_skilltree.experiments.training import course_section

    slope = gym.make("SkillTree/CheetahSlopeRunUp-v0")
    (ramp,) = slope.unwrapped.obstacles
    assert course_section(slope) == (ramp.x, ramp.x + ramp.length)  # the ramp only, not the plateau
    assert course_section(gym.make("SkillTree/CheetahWalk-v0")) is None


def test_truncated_evaluations_drop_later_and_half_written_rows(tmp_path):
    from sb3_skilltree.experiments.training import EVAL_FIELDS, truncate_evaluations, write_rows

    path = tmp_path / "evaluations.csv"
    row = dict.fromkeys(EVAL_FIELDS, 1.0)
    write_rows(path, [{**row, "timesteps": 100}, {**row, "timesteps": 200}, {**row, "timesteps": 300}])
    with open(path, "a") as file:
        file.write("400,5,0,12.5")  # a kill in the middle of a row
    truncate_evaluations(path, after=250)
    assert [int(r["timesteps"]) for r in read_rows(path)] == [100, 200]


def test_a_queued_job_is_skipped_after_an_interrupt():
    class Stopped:
        @staticmethod
        def is_set():
            return True

    job = RunJob(tiny_experiment(), tiny_experiment().arms[0], 0, "runs", 100, False, slots=None, stop=Stopped())
    assert _job(job) is None
    with pytest.raises(FrozenInstanceError):
        job.seed = 1  # type: ignore[misc]
