import pytest

from sb3_skilltree.common import paths


def test_data_folders_are_found():
    assert (paths.zoo_hyperparams_dir() / "ddpg.yml").is_file()
    assert paths.data_dir("trees").is_dir()


def test_hyperparams_file_by_name():
    assert paths.hyperparams_file("ddpg") == paths.hyperparams_file("ddpg.yml")
    assert paths.hyperparams_file("dqn").name == "dqn.yml"
    with pytest.raises(FileNotFoundError, match=r"no hyperparameter file 'nope'.*available: \[.*'ddpg'"):
        paths.hyperparams_file("nope")


def test_pretrained_skill_by_name():
    assert paths.pretrained_skill("walk").name == "walk.skill.pt"
    with pytest.raises(FileNotFoundError, match=r"no shipped skill 'nope'.*'walk'"):
        paths.pretrained_skill("nope")


def test_missing_data_folder_names_both_places():
    with pytest.raises(FileNotFoundError, match="'nothing' folder is missing"):
        paths.data_dir("nothing")
