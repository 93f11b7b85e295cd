import json

import gymnasium as gym
import pytest
from stable_baselines3 import DDPG, DQN

from sb3_skilltree.demo import COURSE, run_demo
from sb3_skilltree.options import OptionsWrapper, Skill, save_skill
from tests.course_helpers import needs_gl


def _tiny_skill(name: str, steps: int, path, chain: dict[str, int] | None = None) -> Skill:
    model = DDPG("MlpPolicy", gym.make(COURSE), policy_kwargs={"net_arch": [8]}, learning_starts=10, seed=1)
    model.learn(20)
    skill = Skill(model, name, 10)
    skill.metadata.update(steps=steps, low_level_steps=steps)
    if chain is not None:  # as train-tree records it: the nodes it was built from and itself
        skill.metadata["training_chain"] = {**chain, name: steps}
    save_skill(skill, path / f"{name}.skill.pt")
    return skill


def _tiny_pretrained(tmp_path, flat: bool = True):
    """Untrained-ish walk_v1/jump_v1, a DQN tree over them (tree_v1) and, with ``flat``, flat_ddpg_v1."""
    pretrained = tmp_path / "pretrained"
    pretrained.mkdir()
    # both fine-tuned from one 40-step walker, which the tree's budget counts once
    skills = [_tiny_skill(name, steps, pretrained, {"walk": 40}) for name, steps in (("walk_v1", 100), ("jump_v1", 50))]
    options = OptionsWrapper(gym.make(COURSE), skills, option_steps=5)
    dqn = DQN("MlpPolicy", options, policy_kwargs={"net_arch": [8]}, seed=0)
    save_skill(
        Skill.from_options(dqn, options, "tree_v1", max_steps=1000), pretrained / "tree_v1.skill.pt", low_level_steps=70
    )
    if flat:
        _tiny_skill("flat_ddpg_v1", 300, pretrained)
    return pretrained


def test_demo_end_to_end_with_tiny_skills(tmp_path, capsys):
    pretrained = _tiny_pretrained(tmp_path)
    results = run_demo(tmp_path / "out", episodes=3, pretrained=pretrained, figure=False, video=False)
    tree = "skill tree (tree_v1: DQN over walk_v1, jump_v1)"
    assert list(results["summary"]) == [tree, "walk_v1 alone", "jump_v1 alone", "flat DDPG (whole budget)"]
    chains = {tree: 40 + 100 + 50 + 70, "walk_v1 alone": 140, "jump_v1 alone": 90, "flat DDPG (whole budget)": 300}
    assert results["budgets"] == chains
    assert set(results["success_margins"]) == {"walk_v1 alone", "jump_v1 alone", "flat DDPG (whole budget)"}
    assert results["layouts"] == [10_000, 10_002]
    assert sum(sum(by_child.values()) for by_child in results["choices"].values()) > 0  # the tree's steps, by place
    assert json.loads((tmp_path / "out" / "results.json").read_text())["table"] == results["table"]
    out = capsys.readouterr().out
    assert "| success | tall boxes cleared |" in out and "paired by layout" in out and "vs jump_v1 alone: " in out


def test_demo_leaves_out_flat_ddpg_until_it_is_shipped(tmp_path):
    results = run_demo(
        tmp_path / "out", episodes=1, pretrained=_tiny_pretrained(tmp_path, flat=False), figure=False, video=False
    )
    assert "flat DDPG (whole budget)" not in results["summary"] and len(results["success_margins"]) == 2


def test_demo_names_a_missing_skill_file(tmp_path):
    pretrained = _tiny_pretrained(tmp_path)
    (pretrained / "jump_v1.skill.pt").unlink()
    with pytest.raises(FileNotFoundError, match=r"jump_v1\.skill\.pt is missing"):
        run_demo(tmp_path / "out", episodes=1, pretrained=pretrained, figure=False, video=False)


@needs_gl
def test_demo_figure_and_clip(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    run_demo(tmp_path / "out", episodes=1, pretrained=_tiny_pretrained(tmp_path, flat=False), figure=True)
    assert (tmp_path / "out" / "demo.png").stat().st_size > 10_000
    assert (tmp_path / "out" / "demo.mp4").stat().st_size > 0 and (tmp_path / "out" / "demo.gif").stat().st_size > 0


def test_demo_without_the_video_extra_still_prints_its_table(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(__import__("sys").modules, "imageio_ffmpeg", None)
    run_demo(tmp_path / "out", episodes=1, pretrained=_tiny_pretrained(tmp_path, flat=False), figure=False)
    out = capsys.readouterr().out
    assert "walk_v1 alone" in out and "no clip: recording needs the video extra" in out
    assert not list((tmp_path / "out").glob("demo.*"))
