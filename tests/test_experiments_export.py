import json

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DDPG

from sb3_skilltree.experiments import run_experiment
from sb3_skilltree.experiments.__main__ import main
from sb3_skilltree.experiments.export import export_run_skill
from sb3_skilltree.experiments.runner import run_dir
from sb3_skilltree.options import load_skill
from sb3_skilltree.options.skill_io import read_skill_metadata
from tests.test_experiments_runner import tiny_experiment, tiny_meta_experiment


def test_a_finished_flat_run_exports_as_a_skill_that_acts_as_its_model(tmp_path):
    experiment = tiny_experiment(arms=tiny_experiment().arms[:1])
    run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    path = export_run_skill(experiment, "ddpg", 0, tmp_path, tmp_path / "flat.skill.pt")
    skill = load_skill(path)
    model = DDPG.load(run_dir(tmp_path, experiment, experiment.arms[0], 0) / "model.zip", device="cpu")
    obs, _ = gym.make("SkillTree/CheetahSlope-v0").reset(seed=1)
    np.testing.assert_allclose(skill.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    metadata = read_skill_metadata(path)["skill"]["metadata"]
    result = json.loads((run_dir(tmp_path, experiment, experiment.arms[0], 0) / "result.json").read_text())
    assert skill.name == "flat" and metadata["low_level_steps"] == result["low_level_steps"] == 300
    assert metadata["evaluation"]["success"] == result["final"]["success"] and metadata["evaluation"]["episodes"] == 2
    assert metadata["training_command"] == "python -m sb3_skilltree.experiments tiny --arms ddpg --seeds 0"


def test_only_finished_flat_runs_export(tmp_path):
    experiment = tiny_experiment()
    with pytest.raises(ValueError, match="holds no finished run"):
        export_run_skill(experiment, "ddpg", 0, tmp_path, tmp_path / "x.skill.pt")
    _, meta = tiny_meta_experiment()
    with pytest.raises(ValueError, match="only a flat arm that trains"):
        export_run_skill(meta, "tree", 0, tmp_path, tmp_path / "x.skill.pt")
    with pytest.raises(ValueError, match="has no arm 'fly'"):
        export_run_skill(experiment, "fly", 0, tmp_path, tmp_path / "x.skill.pt")
    assert not (tmp_path / "x.skill.pt").exists()


def test_export_on_the_command_line_names_what_is_missing(tmp_path, capsys):
    args = ["steps_v1", "--runs-dir", str(tmp_path), "--export", "ddpg_equal", "0", str(tmp_path / "f.skill.pt")]
    assert main(args) == 2
    assert "holds no finished run" in capsys.readouterr().err
    assert main([*args[:4], "ddpg_equal", "zero", str(tmp_path / "f.skill.pt")]) == 2
    assert "SEED must be an integer, got 'zero'" in capsys.readouterr().err
