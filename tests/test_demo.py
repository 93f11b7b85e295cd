import json

import gymnasium as gym
import pytest
from stable_baselines3 import DDPG

from sb3_skilltree.demo import COURSE, run_demo
from sb3_skilltree.options import Skill, save_skill
from tests.course_helpers import needs_gl


def _tiny_skill(name: str, steps: int, path) -> None:
    model = DDPG("MlpPolicy", gym.make(COURSE), policy_kwargs={"net_arch": [8]}, learning_starts=10, seed=1)
    model.learn(20)
    save_skill(Skill(model, name, 10), path / f"{name}.skill.pt", steps=steps, low_level_steps=steps)


def test_demo_end_to_end_with_tiny_skills(tmp_path):
    pretrained = tmp_path / "pretrained"
    pretrained.mkdir()
    for name, steps in (("walk", 100), ("jump", 50), ("flat_ddpg_steps", 300), ("flat_ddpg_steps_meta_budget", 40)):
        _tiny_skill(name, steps, pretrained)
    results = run_demo(
        tmp_path / "out", meta_steps=20, episodes=2, pretrained=pretrained, progress_bar=False, figure=False, video=False
    )
    assert set(results["summary"]) == {
        "skill tree (DQN over walk, jump)",
        "flat DDPG, equal budget",
        "flat DDPG, meta budget only",
        "walk skill alone",
        "jump skill alone",
    }
    tree_budget = results["budgets"]["skill tree (DQN over walk, jump)"]
    assert tree_budget["with_skills"] == 150 + results["meta_low_level_steps"] and 0 < results["meta_low_level_steps"] <= 200
    assert results["budgets"]["flat DDPG, equal budget"] == {"low_level_steps": 300}
    assert json.loads((tmp_path / "out" / "results.json").read_text())["table"] == results["table"]
    assert "obstacles_cleared mean [95% CI]" in results["table"]


@needs_gl
def test_demo_figure_and_clip(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    pretrained = tmp_path / "pretrained"
    pretrained.mkdir()
    for name in ("walk", "jump"):
        _tiny_skill(name, 10, pretrained)
    run_demo(tmp_path / "out", meta_steps=5, episodes=1, pretrained=pretrained, progress_bar=False, figure=True)
    assert (tmp_path / "out" / "demo.png").stat().st_size > 10_000
    assert (tmp_path / "out" / "demo.mp4").stat().st_size > 0 and (tmp_path / "out" / "demo.gif").stat().st_size > 0


def test_demo_without_the_video_extra_still_prints_its_table(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(__import__("sys").modules, "imageio_ffmpeg", None)
    pretrained = tmp_path / "pretrained"
    pretrained.mkdir()
    for name in ("walk", "jump"):
        _tiny_skill(name, 10, pretrained)
    run_demo(tmp_path / "out", meta_steps=5, episodes=1, pretrained=pretrained, progress_bar=False, figure=False)
    out = capsys.readouterr().out
    assert "walk skill alone" in out and "no clip: recording needs the video extra" in out
    assert not list((tmp_path / "out").glob("demo.*"))
