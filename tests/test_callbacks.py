from pathlib import Path

import gymnasium as gym
import pytest
from stable_baselines3 import DDPG

from sb3_skilltree.callbacks import record_evaluation
from sb3_skilltree.experiments import run_experiment
from sb3_skilltree.tree.spec import load_tree_spec
from sb3_skilltree.tree.train import train_tree
from tests.test_experiments_runner import tiny_meta_experiment

event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")

SPEC = """
root: top
nodes:
  walk: {algorithm: ddpg, course: SkillTree/CheetahSteps-v1, env_kwargs: {max_steps: 20}, steps: 60, hyperparams: ddpg,
         overrides: {learning_starts: 20, policy_kwargs: {net_arch: [8]}}}
  jump: {pretrained: jump_v1}
  top: {algorithm: dqn, children: [walk, jump], course: SkillTree/CheetahSteps-v1, env_kwargs: {max_steps: 20},
        steps: 12, option_steps: 5, hyperparams: dqn, overrides: {learning_starts: 4, policy_kwargs: {net_arch: [8]}}}
"""


def scalars(run: Path) -> dict[str, list[float]]:
    """Every scalar of a TensorBoard run folder: tag -> values."""
    accumulator = event_accumulator.EventAccumulator(str(run))
    accumulator.Reload()
    return {tag: [event.value for event in accumulator.Scalars(tag)] for tag in accumulator.Tags()["scalars"]}


def test_train_tree_logs_course_metrics_skill_choices_and_evaluations(tmp_path):
    (tmp_path / "tree.yml").write_text(SPEC)
    train_tree(
        load_tree_spec(tmp_path / "tree.yml"), tmp_path / "out", False, lambda _: None, 1000, 2, None, None, tmp_path / "tb"
    )
    assert sorted(p.name for p in (tmp_path / "tb").iterdir()) == ["top_1", "walk_1"]
    walk = scalars(tmp_path / "tb" / "walk_1")
    assert {"course/obstacles_cleared", "course/is_success", "course/flipped", "course/x_position"} <= set(walk)
    assert {"eval/success_rate", "eval/mean_return", "eval/flip_rate", "eval/mean_obstacles_cleared"} <= set(walk)
    assert "eval/episodes" not in walk and "eval/seed" not in walk  # settings, not measurements
    top = scalars(tmp_path / "tb" / "top_1")
    shares = [top["skills/walk"][-1], top["skills/jump_v1"][-1]]  # the shipped skill keeps its own name
    assert all(0.0 <= share <= 1.0 for share in shares) and sum(shares) == pytest.approx(1.0)
    assert "course/is_success" in top and "eval/success_rate" in top


def test_experiments_log_each_run_with_its_evaluations(tmp_path):
    _, experiment = tiny_meta_experiment()
    run_experiment(
        experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None, tensorboard_log=tmp_path / "tb"
    )
    run = tmp_path / "tb" / "tiny" / "tree_seed0_1"
    figures = scalars(run)
    assert len(figures["eval/success_rate"]) == 2  # the evaluations at 20 and 40 meta-steps
    assert {"skills/walk", "skills/jump", "eval/mean_obstacles_cleared"} <= set(figures)


def test_record_evaluation_needs_a_logger_learn_set_up():
    model = DDPG("MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs={"net_arch": [8]})
    assert record_evaluation(model, {"success_rate": 1.0}) is False


def test_a_bad_tensorboard_folder_is_refused_before_training(tmp_path, monkeypatch, capsys):
    import importlib.util

    from sb3_skilltree.__main__ import main
    from sb3_skilltree.callbacks import check_tensorboard_log

    taken = tmp_path / "a_file"
    taken.write_text("")
    (tmp_path / "tree.yml").write_text(SPEC)
    with pytest.raises(ValueError, match=r"tensorboard_log '.*a_file' is a file, not a folder"):
        train_tree(load_tree_spec(tmp_path / "tree.yml"), tmp_path / "out", tensorboard_log=taken)
    assert not (tmp_path / "out").exists()  # nothing trained
    _, experiment = tiny_meta_experiment()
    with pytest.raises(ValueError, match="is a file, not a folder"):
        run_experiment(experiment, runs_dir=tmp_path / "runs", workers=1, progress_bar=False, tensorboard_log=taken)
    assert not (tmp_path / "runs").exists()
    assert main(["train-tree", str(tmp_path / "tree.yml"), "--tensorboard-log", str(taken)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert main(["experiments", "walk", "--tensorboard-log", str(taken), "--runs-dir", str(tmp_path / "r")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else real(name, *a))
    with pytest.raises(ImportError, match="needs the tensorboard package"):
        check_tensorboard_log(tmp_path / "tb")
    assert check_tensorboard_log(None) is None
