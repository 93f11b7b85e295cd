import sys

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN

from sb3_skilltree.__main__ import main
from sb3_skilltree.options import OptionsWrapper, Skill, load_skill
from sb3_skilltree.video import active_chain, record_video, resolve_skill
from tests.course_helpers import needs_gl

COURSE = "SkillTree/CheetahSteps-v1"


def _tree() -> Skill:
    """An untrained DQN over the shipped walk_v1 and jump_v1, as a tree skill."""
    children = [resolve_skill("walk_v1"), resolve_skill("jump_v1")]
    options = OptionsWrapper(gym.make(COURSE), children, option_steps=3)
    model = DQN("MlpPolicy", options, learning_starts=0, policy_kwargs={"net_arch": [8]}, seed=0, exploration_initial_eps=0)
    return Skill.from_options(model, options, "tree", max_steps=100)


def test_active_chain_names_the_skills_acting():
    tree = _tree()
    assert active_chain(tree) == "tree"
    env = gym.make(COURSE)
    obs, _ = env.reset(seed=0)
    tree.predict(obs)
    assert active_chain(tree) in ("tree > walk_v1", "tree > jump_v1")
    assert active_chain(resolve_skill("walk_v1")) == "walk_v1"


def test_resolve_skill_takes_a_file_or_a_shipped_name(tmp_path):
    from sb3_skilltree.common.paths import pretrained_skill

    assert resolve_skill(pretrained_skill("jump_v1")).name == load_skill(pretrained_skill("jump_v1")).name
    with pytest.raises(FileNotFoundError, match=r"no shipped skill 'nope'.*available"):
        resolve_skill("nope")
    with pytest.raises(FileNotFoundError, match="no skill file"):
        resolve_skill(tmp_path / "missing.skill.pt")


@needs_gl
def test_record_video_of_a_tree_names_the_acting_skill_in_each_frame(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v2 as imageio
    from PIL import Image

    recording = record_video(_tree(), COURSE, tmp_path / "v" / "tree.mp4", seed=20_000, max_steps=12, width=160, height=120)
    assert recording.frames == 13 and recording.labels[0] == "tree  step 0"
    assert all(label.startswith(("tree > walk_v1  step", "tree > jump_v1  step")) for label in recording.labels[1:])
    assert recording.info["x_position"] == pytest.approx(float(recording.labels[-1].split("x ")[1].split(" m")[0]), abs=0.06)
    frames = imageio.mimread(recording.mp4)
    assert len(frames) == 13 and frames[0].shape == (120, 160, 3)
    assert np.asarray(frames[0])[2:10, :60].mean() > 20  # the label: white text on the dark band at the top
    assert Image.open(recording.gif).n_frames == 7 and Image.open(recording.gif).size == (80, 60)
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["tree.gif", "tree.mp4"]  # no temporary left


def test_bad_input_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    skill = resolve_skill("walk_v1")
    with pytest.raises(ValueError, match=r"must end in \.mp4"):
        record_video(skill, COURSE, tmp_path / "v.avi")
    with pytest.raises(ValueError, match="unknown environment id 'Nope-v0'"):
        record_video(skill, "Nope-v0", tmp_path / "v.mp4")
    with pytest.raises(ValueError, match="width must be even"):
        record_video(skill, COURSE, tmp_path / "v.mp4", width=161)
    with pytest.raises(TypeError, match="must be a Skill"):
        record_video("walk_v1", COURSE, tmp_path / "v.mp4")  # type: ignore[arg-type]
    (tmp_path / "folder.mp4").mkdir()
    with pytest.raises(IsADirectoryError, match="is a folder"):
        record_video(skill, COURSE, tmp_path / "folder.mp4")
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(ImportError, match=r"pip install 'sb3-skilltree\[video\]'"):
        record_video(skill, COURSE, tmp_path / "v.mp4")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.mp4"]


@needs_gl
def test_a_failed_write_leaves_nothing_half_written(tmp_path, monkeypatch):
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v2 as imageio

    def broken(path, frames, **kwargs):
        with open(path, "wb") as file:
            file.write(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(imageio, "mimsave", broken)
    with pytest.raises(OSError, match="disk full"):
        record_video(resolve_skill("walk_v1"), COURSE, tmp_path / "v.mp4", max_steps=2, width=64, height=48)
    assert list(tmp_path.iterdir()) == []


@needs_gl
def test_record_video_command(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "jump.mp4"
    argv = ["record-video", "jump_v1", "--env", COURSE, "--out", str(out), "--steps", "5", "--size", "96", "64"]
    assert main(argv) == 0
    assert "6 frames" in capsys.readouterr().out and out.is_file() and out.with_suffix(".gif").is_file()
    assert main(["record-video", "nope", "--env", COURSE]) == 2
    assert "no shipped skill 'nope'" in capsys.readouterr().err
    assert main(["record-video", "jump_v1", "--env", COURSE, "--env-kwargs", "[1]"]) == 2
    assert "--env-kwargs must be a JSON object" in capsys.readouterr().err
